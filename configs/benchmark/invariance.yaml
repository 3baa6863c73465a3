# Placement invariance: quick.yaml's models scored on the same test plans and episodes placed three ways:
# the robot frame (each start at the canvas centre, quick.yaml's data), the robot frame jittered by a
# seeded uniform offset of up to 64 px per axis (frame.jitter, clipped so the footprint stays on the
# canvas), and the footprint centred on the 512 px canvas as RPLAN and the SemSight paper place plans;
# for procedural plans and for R2V plans. Run it with quick.yaml's --out once that run is finished: the
# models are reused, not trained again, and scored on every other dataset (cross_test). A model whose
# canvas mIoU moves little across the three placements reads nothing from where the plan lies.
extends: quick.yaml
name: invariance
datasets:
  jitter64: &procedural {source: procedural, layouts: 540, splits: [240, 100, 200], layouts_per_shard: 25,
                         frame: {jitter: 64}}
  centred: {<<: *procedural, frame: {kind: centred}}
  r2v: &r2v {source: r2v, r2v_dir: data/r2v, splits: [0.8, 0.1, 0.1], layouts_per_shard: 50}
  r2v_jitter64: {<<: *r2v, frame: {jitter: 64}}
  r2v_centred: {<<: *r2v, frame: {kind: centred}}
cross_test: true
drop_models: [ObservedOnly, CopyObserved, FrequencyPrior]
navigation: null
figures:
  enabled: false
