# A selection run (validation only: `test: false` leaves every test split unread): the procedural
# generator preset, chosen by how well a model trained on it scores on R2V's validation split. It is
# real.yaml with its test stages off: PSPNet-procedural (preset lifull) and PSPNet-procedural-corridor
# are scored on the whole R2V validation split beside the R2V-trained PSPNet and the floors, at real.yaml's
# 1,000 iterations; a later real.yaml run with the same --out reuses these trainings. The choice and its
# validation numbers are in docs/results-real.md.
extends: real.yaml
name: select-preset
test: false
navigation: null
figures:
  enabled: false
