# The quick benchmark: runs on a 2-core CPU in under 30 minutes and still shows the paper's two
# headline contrasts: unexplored (SemSight) vs observed-only supervision, and prediction-guided vs
# frontier navigation. Tuned on the development machine (see README "Results").
name: quick
data:
  source: procedural
  layouts: 300
  seed: 0
  workers: 2
  layouts_per_shard: 25
  sim: {}                 # SimConfig defaults: 200 steps, 20 frames every 10 steps
datamodule:
  batch_size: 8
  num_workers: 2
  crop_size: 128
  augment: true
trainer:
  max_steps: 1000
  val_check_interval: 500
  check_val_every_n_epoch: null
  limit_val_batches: 10
  accelerator: auto
  devices: 1
  log_every_n_steps: 20
seeds: [0]
models:
  - name: PSPNet
    class: PSPNet
    init_args: {encoder_name: resnet18, encoder_depth: 3, psp_out_channels: 64, psp_dropout: 0.1, lr: 1.0e-3}
  - name: ObservedOnly
    class: ObservedOnly
    init_args: {encoder_name: resnet18, encoder_depth: 3, psp_out_channels: 64, psp_dropout: 0.1, lr: 1.0e-3}
  - name: CopyObserved
    class: CopyObserved
    train: false
  - name: FrequencyPrior
    class: FrequencyPrior
    train: false
navigation:
  episodes: 200
  split: test
  max_steps: 300
  policies: [frontier, semsight, oracle]
  predictors: [PSPNet]
  pq_sources: [target, global]   # the paper's target head, and the global head's q channel
  margin_px: 16
  render: 2
figures:
  samples: 3
