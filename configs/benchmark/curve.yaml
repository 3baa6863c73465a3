# The learning curve of the quick recipe (docs/results.md, "What longer training buys"): quick.yaml's
# PSPNet on quick.yaml's data, one run of 40,000 iterations (5x the quick schedule of 8,000; the
# polynomial decay spans the 40,000), validated on the whole validation split every 8,000 iterations
# (canvas and inside metrics, frames 0-9), then tested. 66 minutes of training in float32 on a 2-core
# AVX-512 BF16 CPU; outside the quick budget. The data are quick.yaml's, shard for shard (same seed):
# pass --set data.dir=<quick's out>/data and the data stage reuses them.
# The metrics per validation are in <out>/runs/PSPNet-seed0/logs/metrics.csv (val/canvas/*, val/inside/*).
# Everything not listed here is quick.yaml's (`semsight-bench benchmark --config ... --dry-run` prints it all).
extends: quick.yaml
name: curve
trainer:
  max_steps: 40000
  val_check_interval: 8000
  limit_val_batches: 1.0    # the whole validation split at each point of the curve
drop_models: [ObservedOnly, CopyObserved, FrequencyPrior, LayoutPrior]
navigation: null            # no navigation
figures:
  enabled: false
