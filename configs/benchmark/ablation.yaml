# The ablations of the quick recipe, each trained for the same 1,000 iterations (an eighth of quick.yaml's
# PSPNet) so that four trainings fit in a short run on a 2-core CPU:
# - mask supervision (the paper's Fig. 3 contrast): the global loss on unexplored pixels (the paper), on
#   explored pixels only (observed), or on every pixel (all);
# - the sensor: the same recipe on data recorded with a 64 px sensor beside the 36 px default (a shorter
#   range leaves more of the building to predict), with the LayoutPrior floor on both.
# Data and recipe are quick.yaml's; the results are in docs/results.md.
# Everything not listed here is quick.yaml's (`semsight-bench benchmark --config ... --dry-run` prints it all).
extends: quick.yaml
name: ablation
datasets:
  sensor64: {layouts: 540, splits: [240, 100, 200], layouts_per_shard: 25, sim: {range_px: 64}}
trainer:
  max_steps: 1000
  val_check_interval: 1000
drop_models: [ObservedOnly, CopyObserved, FrequencyPrior]
models:
  - name: PSPNet
    supervision: [unexplored, observed, all]
  - name: PSPNet-sensor64
    like: PSPNet
    train_data: sensor64
  - name: LayoutPrior-sensor64
    class_path: LayoutPrior
    train: false
    train_data: sensor64
navigation: null            # no navigation
figures:
  enabled: false
