# A selection run (validation only: `test: false` leaves the test split unread): quick.yaml's PSPNet at
# batch 16 for 4,000 iterations, the same number of training samples as quick.yaml's batch 8 for 8,000 at
# a lower cost per sample on a 2-core CPU (docs/performance.md, "The quick job on a 2-core AVX2 CPU"); the
# learning rate and everything else as in quick.yaml. Compared on the whole validation split with
# quick.yaml's PSPNet and with select-schedule.yaml's shorter schedules (docs/results.md, "Choices made on
# validation", the schedule row).
extends: quick.yaml
name: select-batch
test: false
datamodule:
  batch_size: 16
trainer:
  max_steps: 4000
drop_models: [ObservedOnly, CopyObserved, FrequencyPrior, LayoutPrior]
navigation: null
figures:
  enabled: false
