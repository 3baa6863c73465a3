# A selection run (validation only: `test: false` leaves the test split unread): quick.yaml's recipe
# re-made on the whole validation split. Each PSPNet below is quick.yaml's with one knob changed (the
# learning rate, the Dice term, the class weights of the BCE term, the width of the pyramid-pooling head),
# all trained for 2,000 iterations, a quarter of quick.yaml's schedule: what this run ranks is the recipes
# at 2,000 iterations (the time a 2-core CPU allows for six of them), not at 8,000. The choices and their
# validation numbers are in docs/results.md ("Choices made on validation").
extends: quick.yaml
name: select-recipe
test: false
trainer:
  max_steps: 2000
  val_check_interval: 1000
drop_models: [ObservedOnly, CopyObserved, FrequencyPrior, LayoutPrior]  # floors: select-input.yaml
models:
  - name: PSPNet-unweighted  # BCE without the inverse-square-root class-frequency weights
    like: PSPNet
    init_args: {class_weights: null}
  - name: PSPNet-bce         # the paper's BCE alone, no Dice term
    like: PSPNet
    init_args: {lambda_dice: 0.0}
  - name: PSPNet-lr4e-3      # twice quick.yaml's learning rate
    like: PSPNet
    init_args: {lr: 4.0e-3}
  - name: PSPNet-head64      # half quick.yaml's 128-channel head
    like: PSPNet
    init_args: {psp_out_channels: 64}
  - name: PSPNet-head256     # twice quick.yaml's head
    like: PSPNet
    init_args: {psp_out_channels: 256}
navigation: null
figures:
  enabled: false
