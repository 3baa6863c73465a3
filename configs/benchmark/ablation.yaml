# The ablations of the quick recipe, each trained for the same 1,000 iterations (a third of quick.yaml's
# PSPNet) so that four trainings fit in about half an hour on a 2-core CPU (measured in docs/results.md):
# - mask supervision (the paper's Fig. 3 contrast), scored inside the building: the global loss on
#   unexplored pixels (the paper), on explored pixels only (observed), or on every pixel (all);
# - the sensor: the same recipe on data recorded with the 64 px sensor of protocol v1 beside the 36 px
#   default (a shorter range leaves more of the building to predict), with the LayoutPrior floor on both.
# The data are pinned to generator v2 and the recipe is quick.yaml's before the recipe sweep (lr 1e-3,
# 64-channel head): the run measured in docs/results.md, which was made with that default generator.
name: ablation
data:
  source: procedural
  layouts: 300
  seed: 0
  workers: 2
  layouts_per_shard: 25
  sim: {}                 # SimConfig defaults: 36 px sensor
  procedural: {generator: v2}
datasets:
  sensor64: {source: procedural, layouts: 300, seed: 0, workers: 2, layouts_per_shard: 25, sim: {range_px: 64},
             procedural: {generator: v2}}
datamodule:
  batch_size: 8
  num_workers: 2
  crop_size: 256
  augment: true
  early_states: 0.2
trainer:
  max_steps: 1000
  val_check_interval: 1000
  check_val_every_n_epoch: null
  limit_val_batches: 10
  accelerator: auto
  devices: 1
  log_every_n_steps: 20
seeds: [0]
models:
  - name: PSPNet
    class: PSPNet
    init_args: {encoder_name: resnet18, encoder_depth: 3, psp_out_channels: 64, psp_dropout: 0.1, lr: 1.0e-3,
                input_downsample: 2}
    supervision: [unexplored, observed, all]
  - name: PSPNet-sensor64
    class: PSPNet
    train_data: sensor64
    init_args: {encoder_name: resnet18, encoder_depth: 3, psp_out_channels: 64, psp_dropout: 0.1, lr: 1.0e-3,
                input_downsample: 2}
  - name: LayoutPrior
    class: LayoutPrior
    train: false
  - name: LayoutPrior-sensor64
    class: LayoutPrior
    train: false
    train_data: sensor64
figures:
  enabled: false
