# The quick benchmark in the centred frame: each plan's footprint box centred on a 256 px canvas, as RPLAN
# and the SemSight paper place plans (a model can read where the rest of the building lies from the
# placement; benchmarks/leak_probe.py measures how much). Kept for the comparison with the paper's setting;
# everything else is quick.yaml's. docs/results.md reports it in its own section.
extends: quick.yaml
name: centred
data:
  frame: {kind: centred, canvas: 256}
