# A selection run (validation only: `test: false` leaves the test split unread): quick.yaml's PSPNet with
# its loss read on 4 x 4 cells of the 256 px crop (`loss_downsample: 4`, the network's input resolution)
# instead of on every pixel, at quick.yaml's full 8,000-iteration schedule. It is adopted only if its
# whole-validation canvas mIoU is within two seed standard deviations of the per-pixel loss's three-seed
# mean (docs/results.md, "Choices made on validation").
extends: quick.yaml
name: select-loss
test: false
drop_models: [ObservedOnly, CopyObserved, FrequencyPrior, LayoutPrior]
models:
  - name: PSPNet-cells
    like: PSPNet
    init_args: {loss_downsample: 4}
navigation: null
figures:
  enabled: false
