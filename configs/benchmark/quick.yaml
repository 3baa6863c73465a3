# The quick benchmark: the whole job (data, two trained predictors, three non-learned baselines,
# navigation, figures) on a 2-core CPU; its measured time and results are in docs/results.md.
# Data: 540 procedural apartments (preset lifull), 240 train / 100 validation / 200 test layouts, the
# default robot frame (each episode's start at the centre of a 512 px canvas, docs/generate.md), the
# default 36 px sensor, 20 recorded frames.
# Models: PSPNet on a ResNet-18 cut at depth 3, trained on random 256 px crops of the canvas
# (augment: rotation, flip, crop) average-pooled to 64 px (input_downsample 4: the whole 512 px canvas
# is seen at 128 px at evaluation; chosen on validation, docs/results.md), a 128-channel pyramid head,
# channels-last memory, precision auto (bfloat16 autocast where the hardware computes bf16 natively,
# float32 elsewhere; the loss stays float32; docs/performance.md#precision-per-machine),
# 8,000 Adam iterations at batch 8, lr 2e-3 with the paper's polynomial decay, a soft Dice term on the
# room classes beside the paper's BCE, the loss read on 4 x 4 cells of the crop (loss_downsample: the
# network's input resolution; chosen on validation, select-loss.yaml), without test-time augmentation (tta: true averages the 8 flips and
# quarter turns at 8x the cost of every evaluation); tested on the whole canvas.
# ObservedOnly is the same network supervised on explored pixels only, given 1,000 iterations (its
# failure is structural: it is never shown that unexplored space beyond the walls is outside). A fifth
# of the training samples are earlier steps replayed from the stored paths (early_states), because
# navigation asks for predictions from step 0.
name: quick
data:
  source: procedural
  layouts: 540
  splits: [240, 100, 200]   # layout counts: train, validation (every choice), test (read once, at the end)
  seed: 0
  workers: 2
  layouts_per_shard: 25
  sim: {}                 # SimConfig defaults: 36 px sensor, 200 steps, 20 frames every 10 steps
  frame: {}               # FrameConfig defaults: the robot frame on a 512 px canvas
  procedural: {preset: lifull}
datamodule:
  batch_size: 8
  num_workers: 1          # one loader process: on 2 cores a second one competes with training (~10 ms/iteration)
  crop_size: 256
  augment: true
  early_states: 0.2
trainer:
  max_steps: 8000
  val_check_interval: 2000
  check_val_every_n_epoch: null
  limit_val_batches: 10
  accelerator: auto
  devices: 1
  precision: auto         # bf16-mixed where the hardware computes bf16 natively, else 32-true; baselines: float32
  log_every_n_steps: 20
seeds: [0]
models:                   # LightningCLI blocks: class_path (a built-in class name or a dotted path) + init_args
  - name: PSPNet
    class_path: PSPNet
    init_args: {encoder_name: resnet18, encoder_depth: 3, psp_out_channels: 128, psp_dropout: 0.1, lr: 2.0e-3,
                input_downsample: 4, channels_last: true, lambda_dice: 1.0, tta: false, loss_downsample: 4}
  - name: ObservedOnly
    like: PSPNet            # PSPNet's init_args, with class_path ObservedOnly
    class_path: ObservedOnly
    trainer: {max_steps: 1000, val_check_interval: 500}
  - name: CopyObserved
    class_path: CopyObserved
    train: false
  - name: FrequencyPrior
    class_path: FrequencyPrior
    train: false
  - name: LayoutPrior     # the non-learned floor that scores above 0 inside the building
    class_path: LayoutPrior
    train: false
navigation:
  episodes: 200
  split: test
  max_steps: 300
  policies: [frontier, semsight, oracle]
  predictors: [PSPNet]
  pq_sources: [target, global, truth]   # the paper's target head, the global head's channel q, the ceiling
  render: 2
  precision: auto         # the model's forward pass, resolved as in training and test
figures:
  samples: 3
