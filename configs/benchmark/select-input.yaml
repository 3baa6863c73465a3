# A selection run (validation only: `test: false` leaves the test split unread): the network's input
# resolution on the robot frame's 512 px canvas, and test-time augmentation. The PSPNets train on random
# 256 px crops for 1,000 iterations; input_downsample 2 runs the network at 256 px on the whole canvas at
# evaluation (4x the pixels of 4), input_downsample 4 at 128 px; the third is the second with tta (the 8
# flips and quarter turns averaged: 8x the cost of every evaluation). The choice and its validation
# numbers are in docs/results.md ("Choices made on validation").
extends: quick.yaml
name: select-input
test: false
trainer:
  max_steps: 1000
  val_check_interval: 500
drop_models: [ObservedOnly, CopyObserved, FrequencyPrior]
models:
  - name: PSPNet             # the input resolution quick.yaml had before this selection
    init_args: {input_downsample: 2}
  - name: PSPNet-ds4         # quick.yaml's choice
    like: PSPNet
    init_args: {input_downsample: 4}
  - name: PSPNet-ds4-tta
    like: PSPNet-ds4
    init_args: {tta: true}
navigation: null
figures:
  enabled: false
