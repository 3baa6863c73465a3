# Real apartments: trained and tested on R2V floorplans (Raster-to-Vector annotations of LIFULL HOME'S
# plans, split by plan, at physical scale: docs/real-plans.md), plus the cross-source rows: models trained
# on the two procedural presets (lifull, the default, and corridor) tested on R2V, and the R2V-trained model
# tested on procedural plans; the preset is chosen on R2V validation (docs/results-real.md). The quick.yaml
# recipe at 1,000 iterations, so that the trainings fit in about half an hour on a 2-core CPU.
# r2v_dir: the folder that `semsight-bench download r2v --out data/r2v` makes (the verified annotations of
# art-programmer/FloorplanTransformation, docs/real-plans.md); relative to the working directory, like --out.
# Elsewhere: --set data.r2v_dir=DIR.
# Everything not listed here is quick.yaml's (`semsight-bench benchmark --config ... --dry-run` prints it all).
extends: quick.yaml
name: real
data:
  source: r2v
  r2v_dir: data/r2v
  layouts: null           # every accepted R2V plan
  splits: [0.8, 0.1, 0.1] # fractions of the accepted plans: train, validation (choices), test (read once)
  layouts_per_shard: 50
datasets:                 # quick.yaml's procedural data, one dataset per preset
  procedural: &procedural {source: procedural, layouts: 540, splits: [240, 100, 200], layouts_per_shard: 25}
  procedural_corridor: {<<: *procedural, procedural: {preset: corridor}}
cross_test: true
trainer:
  max_steps: 1000
  val_check_interval: 1000
drop_models: [ObservedOnly, FrequencyPrior]
models:
  - name: PSPNet-procedural
    like: PSPNet
    train_data: procedural
  - name: PSPNet-procedural-corridor
    like: PSPNet
    train_data: procedural_corridor
navigation:               # on R2V test episodes: the R2V-trained and the procedural-trained model steer
  episodes: 100
  predictors: [PSPNet, PSPNet-procedural]
  pq_sources: [target, truth]
