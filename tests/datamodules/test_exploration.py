"""ExplorationDataModule in cached mode, augmentation alignment, errors, class weights, workers."""

import json

import numpy as np
import pytest
import torch

from datamodules import ExplorationDataModule, class_weights_from_frequencies
from datamodules.augment import AugmentConfig, AugmentParams, draw_params, warp_plane
from datamodules.samples import ExpandedBatch, SampleWriter, alloc_compact_batch, expand_batch, numpy_views
from datamodules.synthetic import write_synthetic_dataset
from semsight_bench import encoding as enc
from semsight_bench import semantics as sem
from semsight_bench.errors import UserError


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("synthetic")
    write_synthetic_dataset(d, 20, layouts_per_shard=8, seed=3, size=64, steps=40, num_frames=8)
    return d


def _dm(data_dir, **kw):
    kw.setdefault("num_workers", 0)
    kw.setdefault("batch_size", 4)
    kw.setdefault("crop_size", 64)
    kw.setdefault("train_frames", [0, 1, 2, 3])
    return ExplorationDataModule(str(data_dir), **kw)


def test_batch_contract_and_frames(data_dir):
    dm = _dm(data_dir)
    dm.setup("fit")
    assert dm.num_channels == 14
    batch = dm.expand(next(iter(dm.train_dataloader())))
    assert batch["x"].shape == (4, 14, 64, 64) and batch["x"].dtype == torch.float32
    assert batch["labels"].dtype == torch.int64 and batch["labels"].shape == (4, 64, 64)
    assert batch["explored"].dtype == torch.bool and batch["target"].dtype == torch.float32
    for key in ("query", "layout_index", "frame"):
        assert batch[key].dtype == torch.int64 and batch[key].shape == (4,)
    assert set(batch["x"].unique().tolist()) <= {0.0, 1.0}
    torch.testing.assert_close(batch["target"], (batch["labels"] == batch["query"].view(-1, 1, 1)).float())
    assert len(dm.train_dataloader().dataset) == 16 * 4  # 16 train layouts x 4 frames
    assert len(dm.val_dataloader().dataset) == 2 * 8  # eval frames default: all 8
    frames = torch.cat([b["frame"] for b in dm.train_dataloader()])
    assert set(frames.tolist()) == {0, 1, 2, 3}


def test_loader_samples_equal_encode_input(data_dir):
    dm = _dm(data_dir, augment=False)
    store = dm.store("val")
    batch = dm.expand(next(iter(dm.val_dataloader())))
    for b in range(4):
        li, k = store.locate(b)
        ref = enc.encode_input(store.labels[li], store.path[li], store.step_of(li, k),
                               store.explored_mask(li, k) == 1)
        np.testing.assert_array_equal(batch["x"][b].numpy(), ref)
        np.testing.assert_array_equal(store.class_counts[li, k],
                                      enc.class_counts(store.labels[li], store.explored_mask(li, k)))
        assert batch["query"][b] == enc.eval_query(store.labels[li], store.explored_mask(li, k),
                                                   store.layout_ids[li], k)


def test_tensor_op_expansion_equals_compiled_expansion(data_dir):
    batch = next(iter(_dm(data_dir).train_dataloader()))
    a, b = expand_batch(batch), expand_batch(batch, compiled_on_cpu=False)
    for key in a:
        assert torch.equal(a[key], b[key]), key


def test_lazy_batch_writes_x_when_read_and_pools_straight_from_the_packed_bytes(data_dir):
    compact = next(iter(_dm(data_dir, augment=False).val_dataloader()))
    eager = expand_batch(compact)
    lazy = expand_batch(compact, lazy_input=True)
    assert isinstance(lazy, ExpandedBatch) and not {"x", "labels", "explored", "target"} & set(lazy)
    counts = lazy.cell_counts(4)  # straight from the packed bytes, before labels and explored exist
    n, h, w = eager["labels"].shape
    assert "labels" not in lazy and counts.shape == (n, 2, 10, h // 4, w // 4)
    label_bytes = lazy.label_bytes()  # what the metrics read, also straight from the packed bytes
    assert "labels" not in lazy and label_bytes.dtype == torch.uint8
    assert torch.equal(label_bytes.long(), eager["labels"])
    slow = expand_batch(compact, compiled_on_cpu=False, lazy_input=True).cell_counts(4)  # from the labels
    assert torch.equal(counts, slow)
    assert torch.equal(counts.sum(dim=(1, 2)), torch.full_like(counts[:, 0, 0], 16.0))
    for key in ("labels", "explored", "target", "query"):
        assert torch.equal(lazy[key], eager[key]), key
    pooled = lazy.pooled_input(2)
    assert "x" not in lazy  # the pooled input did not need the full-resolution planes
    assert torch.equal(pooled, torch.nn.functional.avg_pool2d(eager["x"], 2))
    assert torch.equal(lazy["x"], eager["x"]) and "x" in lazy
    assert torch.equal(lazy.label_bytes(), label_bytes)  # from the labels, once they exist
    assert torch.equal(lazy.pooled_input(2), pooled)  # from x, once it exists
    assert expand_batch(lazy) is lazy
    with pytest.raises(KeyError):
        lazy["no_such_key"]
    hooked = _dm(data_dir).on_after_batch_transfer(compact, 0)  # what Lightning hands the predictors
    assert isinstance(hooked, ExpandedBatch) and "x" not in hooked


def test_full_batches_from_workers_equal_compact_expanded(data_dir):
    a = next(iter(_dm(data_dir).val_dataloader()))
    b = next(iter(_dm(data_dir, compact_batches=False).val_dataloader()))
    a = expand_batch(a)
    assert set(a) == set(b)
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0)


@pytest.mark.parametrize("params", [AugmentParams(90.0, False, (0, 0)), AugmentParams(-37.0, True, (5, -3))])
def test_augmentation_keeps_input_and_target_aligned(data_dir, params):
    dm = _dm(data_dir)
    store = dm.store("train")
    cfg = AugmentConfig(180.0, 0.5, 48, 8)
    li, k = 3, 2
    writer = SampleWriter(cfg, train=True)
    batch = alloc_compact_batch(1, 48, 48, shared=False)
    writer.write(store, li, k, numpy_views(batch), 0, np.random.default_rng(0), params=params)
    full = expand_batch(batch)
    labels, explored = store.labels[li], store.explored_mask(li, k)
    ref = enc.encode_input(labels, store.path[li], store.step_of(li, k), explored == 1)
    for c in range(14):  # every channel equals the nearest-warped channel of the un-augmented input
        np.testing.assert_array_equal(full["x"][0, c].numpy(), warp_plane(ref[c], params, 48),
                                      err_msg=f"channel {c}")
    warped_labels = warp_plane(labels, params, 48, fill=sem.OUTSIDE)
    warped_explored = warp_plane(explored, params, 48)
    np.testing.assert_array_equal(full["labels"][0].numpy(), warped_labels)
    np.testing.assert_array_equal(full["x"][0, 3].numpy(), warped_explored.astype(np.float32))
    np.testing.assert_array_equal(full["explored"][0].numpy(), warped_explored == 1)
    wall = full["labels"][0] == sem.WALL
    assert wall.any()
    # a seen wall stays a wall obstacle
    assert torch.equal(full["x"][0, 2].bool(), wall & full["explored"][0])
    assert torch.equal(full["target"][0], (full["labels"][0] == full["query"][0]).float())


def test_quarter_turn_moves_a_wall_pixel_where_expected():
    plane = np.zeros((8, 8), np.uint8)
    plane[1, 6] = sem.WALL
    out = warp_plane(plane, AugmentParams(90.0, False, (0, 0)), 8)
    np.testing.assert_array_equal(out, np.rot90(plane))  # +90 deg = counter-clockwise
    flipped = warp_plane(plane, AugmentParams(0.0, True, (0, 0)), 8)
    np.testing.assert_array_equal(flipped, plane[:, ::-1])


def test_padding_fill_values():
    params = AugmentParams(0.0, False, (-4, -4))
    labels = np.full((8, 8), sem.BEDROOM, np.uint8)
    out = warp_plane(labels, params, 8, fill=sem.OUTSIDE)
    assert (out[:4] == sem.OUTSIDE).all() and (out[4:, 4:] == sem.BEDROOM).all()


def test_draw_params_ranges():
    rng = np.random.default_rng(0)
    cfg = AugmentConfig(30.0, 0.5, 60, 4)
    ps = [draw_params(rng, cfg, (64, 64)) for _ in range(300)]
    assert all(-30 <= p.angle <= 30 for p in ps)
    assert 0.3 < np.mean([p.flip for p in ps]) < 0.7
    offs = np.array([p.offset for p in ps])
    assert offs.min() == -4 and offs.max() == 8


def test_augmentation_only_on_train(data_dir):
    dm = _dm(data_dir, crop_size=48)
    assert dm.expand(next(iter(dm.train_dataloader())))["labels"].shape[-1] == 48
    assert dm.expand(next(iter(dm.val_dataloader())))["labels"].shape[-1] == 64
    off = _dm(data_dir, crop_size=48, augment=False)
    assert off.expand(next(iter(off.train_dataloader())))["labels"].shape[-1] == 64


def test_no_layout_in_two_splits(data_dir):
    dm = _dm(data_dir)
    ids = {s: set(dm.layout_ids(s)) for s in ("train", "val", "test")}
    assert sum(len(v) for v in ids.values()) == 20
    assert (not (ids["train"] & ids["val"]) and not (ids["train"] & ids["test"])
            and not (ids["val"] & ids["test"]))


def test_missing_manifest(tmp_path):
    dm = ExplorationDataModule(str(tmp_path), num_workers=0)
    with pytest.raises(UserError, match="manifest not found"):
        dm.setup("fit")


def test_wrong_format_version(data_dir, tmp_path):
    raw = json.loads((data_dir / "manifest.json").read_text())
    raw["version"] = 99
    (tmp_path / "manifest.json").write_text(json.dumps(raw))
    with pytest.raises(UserError, match="'version' is 99"):
        ExplorationDataModule(str(tmp_path), num_workers=0).setup("fit")


def test_truncated_shard(data_dir, tmp_path):
    import shutil

    for p in data_dir.iterdir():
        shutil.copy(p, tmp_path / p.name)
    victim = tmp_path / "train-000000.npz"
    victim.write_bytes(victim.read_bytes()[:5000])
    with pytest.raises(UserError, match="checksum mismatch"):
        _dm(tmp_path).setup("fit")
    with pytest.raises(UserError, match="truncated"):
        _dm(tmp_path, verify_checksums=False).setup("fit")


def test_frames_outside_recording_give_clear_error(data_dir):
    with pytest.raises(UserError, match="frame index 8 outside the 8 recorded frames"):
        _dm(data_dir, train_frames=[0, 8]).setup("fit")


@pytest.mark.parametrize("kwargs, match", [
    ({"mode": "disk"}, "data.mode"), ({"batch_size": 0}, "data.batch_size"),
    ({"hflip_prob": 2.0}, "hflip_prob"), ({"train_frames": [1, 1]}, "data.train_frames"),
    ({"class_weights": [1.0] * 3}, "data.class_weights"),
])
def test_bad_arguments(data_dir, kwargs, match):
    with pytest.raises(UserError, match=match):
        _dm(data_dir, **kwargs)


def test_cached_mode_needs_data_dir():
    with pytest.raises(UserError, match="data_dir"):
        ExplorationDataModule(None)


def test_class_weights_formula(data_dir):
    f = np.array([0.3, 0.2, 0.1, 0.05, 0.05, 0.0, 0.02, 0.08, 0.0, 0.2])
    w = class_weights_from_frequencies(f).numpy()
    ok = f > 0
    expect = 1 / np.sqrt(f[ok] / f[ok].sum())
    full = np.full(10, expect.max())
    full[ok] = expect
    np.testing.assert_allclose(w, full / full.mean(), rtol=1e-6)
    assert np.isfinite(w).all() and abs(w.mean() - 1) < 1e-6 and w[5] == w.max()
    assert torch.equal(class_weights_from_frequencies([0.0] * 10), torch.ones(10))
    dm = _dm(data_dir)
    manifest = json.loads((data_dir / "manifest.json").read_text())
    torch.testing.assert_close(dm.class_weights,
                               class_weights_from_frequencies(manifest["class_frequencies"]))
    override = [2.0] * 10
    assert dm.class_weights.dtype == torch.float32 and dm.class_weights.shape == (10,)
    torch.testing.assert_close(_dm(data_dir, class_weights=override).class_weights, torch.full((10,), 2.0))


def test_iter_train_labels(data_dir):
    dm = _dm(data_dir)
    labels = list(dm.iter_train_labels())
    assert len(labels) == 16 and labels[0].dtype == np.uint8 and labels[0].shape == (64, 64)
    assert len(list(dm.iter_train_labels(limit=3))) == 3


def test_two_persistent_workers_match_main_process(data_dir):
    main = _dm(data_dir, num_workers=0, seed=5)
    workers = _dm(data_dir, num_workers=2, persistent_workers=True, seed=5)
    for epoch in range(2):
        a = [main.expand(b) for b in main.val_dataloader()]
        loader = workers.val_dataloader()
        b = [workers.expand(x) for x in loader]
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            for key in x:
                assert torch.equal(x[key], y[key]), (epoch, key)
    tl = workers.train_dataloader()
    seen = [torch.stack([b["layout_index"], b["frame"]], 1) for _ in range(2) for b in tl]
    pairs = torch.cat(seen)
    assert pairs.shape[0] == 2 * 16 * 4
    assert len({tuple(p) for p in pairs.tolist()}) == 16 * 4  # each epoch sees every train sample once


def test_distributed_sampler_splits_cached_samples_between_ranks(data_dir):
    from torch.utils.data import DataLoader, DistributedSampler

    from datamodules.datasets import passthrough_collate

    ds = _dm(data_dir).train_dataloader().dataset
    seen = []
    for rank in range(2):
        sampler = DistributedSampler(ds, num_replicas=2, rank=rank, shuffle=True, seed=0)
        loader = DataLoader(ds, batch_size=4, sampler=sampler, collate_fn=passthrough_collate)
        seen.append({(int(li), int(f))
                     for b in loader for li, f in zip(b["layout_index"], b["frame"], strict=True)})
    assert not (seen[0] & seen[1]) and len(seen[0] | seen[1]) == len(ds)


def test_early_states_replay_earlier_steps(tmp_path):
    """early_states=1: every training sample is its episode at a step <= its frame's, E_t replayed exactly."""
    from datamodules import ExplorationDataModule
    from semsight_bench.dataset.generate import GenerateConfig, generate_dataset
    from semsight_bench.sim import SimConfig
    from semsight_bench.sim.replay import ExploredReplay

    sim = SimConfig(max_steps=20, frame_every=10, num_frames=2)
    generate_dataset(GenerateConfig(layouts=4, layouts_per_shard=2, sim=sim.to_dict()), tmp_path / "d",
                     progress=False)
    dm = ExplorationDataModule(data_dir=str(tmp_path / "d"), batch_size=4, num_workers=0, augment=False,
                               early_states=1.0, train_frames=[1])
    dm.setup("fit")
    batch = dm.expand(next(iter(dm.train_dataloader())))
    store = dm.store("train")
    replay = ExploredReplay(sim)
    recorded = [store.explored_mask(int(i), 0).astype(bool) for i in batch["layout_index"]]
    shrunk = 0
    for b, layout in enumerate(batch["layout_index"].tolist()):
        e = batch["explored"][b].numpy()
        assert (e <= recorded[b]).all()  # an earlier state sees a subset of the frame's
        # it is exactly the replay at some step <= 20
        assert any(np.array_equal(e, replay.explored_at(store.labels[layout], store.path[layout], t))
                   for t in range(21))
        shrunk += int(e.sum() < recorded[b].sum())
    assert shrunk >= 1
    with pytest.raises(UserError, match="early_states"):
        ExplorationDataModule(data_dir=str(tmp_path / "d"), early_states=1.5)
