# A CPU-sized SemSight run (the quick benchmark's recipe for 1,000 iterations): PSPNet on a ResNet-18
# cut at depth 3 that sees its input average-pooled by 4 (input_downsample 4: the robot frame's 512 px
# canvas at 128 px), a 128-channel pyramid head, channels-last memory, batch 8, 1000 iterations of Adam
# with the paper's polynomial decay (lr raised to 2e-3 for the short schedule) and a soft Dice term on
# the room classes beside the paper's BCE, a fifth of the samples replayed earlier steps, precision auto
# (bfloat16 autocast where the CPU computes bf16 natively, float32 elsewhere; the loss stays float32),
# no test-time augmentation; evaluated on full maps.
#   semsight-bench generate --source procedural --layouts 300 --out data/semsight --workers 2 --seed 0
#   semsight-bench fit  --config configs/cpu.yaml
#   semsight-bench test --config configs/cpu.yaml --ckpt_path runs/cpu/lightning_logs/version_0/checkpoints/last.ckpt
# Baselines on the same data: --model ObservedOnly (same init args), --model CopyObserved, --model LayoutPrior.
seed_everything: 0
trainer:
  accelerator: cpu
  precision: auto
  max_steps: 1000
  val_check_interval: 500
  check_val_every_n_epoch: null
  limit_val_batches: 20
  log_every_n_steps: 20
  num_sanity_val_steps: 0
  default_root_dir: runs/cpu
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        save_last: true
        filename: "step{step:06d}"
        auto_insert_metric_name: false
model:
  class_path: predictors.PSPNet
  init_args:
    encoder_name: resnet18
    encoder_depth: 3
    encoder_weights: null
    psp_out_channels: 128
    psp_dropout: 0.1
    query_mode: film
    supervision: unexplored
    lambda_dice: 1.0
    lr: 2.0e-3
    min_lr: 1.0e-5
    poly_power: 0.9
    input_downsample: 4
    channels_last: true
    tta: false
data:
  class_path: datamodules.ExplorationDataModule
  init_args:
    data_dir: data/semsight
    batch_size: 8
    num_workers: 1
    crop_size: 256
    early_states: 0.2
