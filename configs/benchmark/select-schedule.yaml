# A selection run (validation only: `test: false` leaves the test split unread): quick.yaml's PSPNet
# trained on shorter schedules, each a whole schedule of that length (the polynomial decay spans it):
# PSPNet here is 4,000 iterations, PSPNet-6000 6,000. It measures on the whole validation split what a
# schedule short enough for the time budget of an AVX2-only CPU would cost against quick.yaml's 8,000
# iterations (docs/results.md, "Choices made on validation", the schedule row; docs/performance.md).
extends: quick.yaml
name: select-schedule
test: false
trainer:
  max_steps: 4000
drop_models: [ObservedOnly, CopyObserved, FrequencyPrior, LayoutPrior]
models:
  - name: PSPNet-6000
    like: PSPNet
    trainer: {max_steps: 6000}
navigation: null
figures:
  enabled: false
