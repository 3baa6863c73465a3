# A selection run (validation only: `test: false` leaves the test split unread): quick.yaml's PSPNet, whose
# loss is read on 4 x 4 cells of the 256 px crop (`loss_downsample: 4`, the network's input resolution),
# against the same network with the loss on every pixel (`loss_downsample: 1`), both at quick.yaml's full
# 8,000-iteration schedule. The rule, fixed before the run: the cells are kept if their whole-validation
# canvas mIoU is within two seed standard deviations of the per-pixel loss's three-seed mean (27.2 +- 0.4,
# so >= 26.4); they scored 27.0 and were kept (docs/results.md, "Choices made on validation").
extends: quick.yaml
name: select-loss
test: false
drop_models: [ObservedOnly, CopyObserved, FrequencyPrior, LayoutPrior]
models:
  - name: PSPNet-pixels
    like: PSPNet
    init_args: {loss_downsample: 1}
navigation: null
figures:
  enabled: false
