"""Streaming mode: same samples as cached shards, worker/rank seeding, fixed evaluation sets."""

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from datamodules import ExplorationDataModule
from datamodules.datasets import (
    EpochDataLoader,
    FrameDataset,
    StreamingTrainDataset,
    StreamSpec,
    eval_layout_seeds,
    simulate_layout,
    train_layout_seed,
)
from datamodules.samples import expand_batch

SIM = {"max_steps": 40, "frame_every": 4, "num_frames": 10}


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    from semsight_bench.dataset.generate import GenerateConfig, generate_dataset

    out = tmp_path_factory.mktemp("generated")
    cfg = GenerateConfig(layouts=4, seed=11, splits=(0.5, 0.25, 0.25), layouts_per_shard=1, sim=SIM)
    generate_dataset(cfg, out, workers=1, progress=False)
    return out, cfg


def _spec(seed=11):
    from semsight_bench.floorplans.procedural import ProceduralConfig
    from semsight_bench.sim import SimConfig

    return StreamSpec(seed, SimConfig.from_dict(SIM), ProceduralConfig())


def test_stored_frame_equals_frame_simulated_on_the_fly(generated):
    out, cfg = generated
    cached = ExplorationDataModule(str(out), num_workers=0, augment=False)
    streaming = ExplorationDataModule(str(out), mode="streaming", num_workers=0, augment=False, seed=cfg.seed)
    spec = streaming.stream_spec()
    assert spec.sim.to_dict() == _spec().sim.to_dict()
    for split in ("train", "val", "test"):
        stored = cached.store(split)
        for li in range(stored.num_layouts):
            live = simulate_layout(spec, int(stored.seeds[li]), stored.frames)
            np.testing.assert_array_equal(live.labels[0], stored.labels[li])
            np.testing.assert_array_equal(live.explored[0], stored.explored[li])
            # computed == generate's
            np.testing.assert_array_equal(live.class_counts[0], stored.class_counts[li])
            a = FrameDataset(stored, None, train=False)
            b = FrameDataset(live, None, train=False)
            n = len(stored.frames)
            xa = expand_batch(a.__getitems__(list(range(li * n, (li + 1) * n))))
            xb = expand_batch(b.__getitems__(list(range(n))))
            for key in ("x", "labels", "explored", "query", "target", "frame"):
                assert torch.equal(xa[key], xb[key]), (split, li, key)


def test_stream_partition_is_disjoint_and_complete():
    ds = StreamingTrainDataset(_spec(), [0, 1], 4, None, layouts_per_epoch=23, world_size=2)
    for epoch in (0, 1):
        parts = [ds.stream_layouts(epoch, r, w, 3) for r in range(2) for w in range(3)]
        flat = [g for p in parts for g in p]
        assert sorted(flat) == list(range(epoch * 23, epoch * 23 + 23))
        assert all(p for p in parts)


def _stream_batches(seed, epochs=2, workers=2, rank=0, world=1, persistent=True):
    ds = StreamingTrainDataset(_spec(seed), [0, 3], batch_size=3, augment=None, layouts_per_epoch=4,
                               buffer_layouts=2, rank=rank, world_size=world)
    loader = EpochDataLoader(ds, batch_size=None, num_workers=workers,
                             persistent_workers=persistent and workers > 0)
    return [[{k: v.clone() for k, v in b.items()} for b in loader] for _ in range(epochs)]


def _layouts(epoch_batches):
    return [int(s) for b in epoch_batches for s in b["layout_index"]]


def test_worker_seeding_distinct_and_reproducible():
    first = _stream_batches(5)
    again = _stream_batches(5)
    for e1, e2 in zip(first, again, strict=True):  # reproducible
        assert len(e1) == len(e2)
        for a, b in zip(e1, e2, strict=True):
            for key in a:
                assert torch.equal(a[key], b[key]), key
    e0, e1 = first
    assert sorted(set(_layouts(e0))) == sorted(train_layout_seed(5, g) for g in range(4))
    assert sorted(set(_layouts(e1))) == sorted(train_layout_seed(5, g) for g in range(4, 8))  # epochs differ
    assert len(_layouts(e0)) == 4 * 2  # every frame of every layout once
    # the same epoch without persistent workers (fresh workers each epoch) gives the same layouts
    fresh = _stream_batches(5, epochs=2, workers=1, persistent=False)
    assert sorted(_layouts(fresh[1])) == sorted(_layouts(e1))


def test_ranks_see_different_layouts():
    r0 = set(_layouts(_stream_batches(5, epochs=1, workers=0, rank=0, world=2)[0]))
    r1 = set(_layouts(_stream_batches(5, epochs=1, workers=0, rank=1, world=2)[0]))
    assert r0 and r1 and not (r0 & r1)


def test_streaming_datamodule_eval_sets_fixed_and_excluded(tmp_path):
    kw = dict(mode="streaming", sim=SIM, num_workers=0, batch_size=4, val_layouts=2, test_layouts=1, seed=3,
              layouts_per_epoch=2, train_frames=[0, 1], eval_frames=[0, 9])
    a, b = ExplorationDataModule(**kw), ExplorationDataModule(**kw)
    a.setup("fit")
    b.setup("validate")
    va, vb = a.store("val"), b.store("val")
    np.testing.assert_array_equal(va.labels, vb.labels)
    np.testing.assert_array_equal(va.explored, vb.explored)
    assert list(va.seeds) == eval_layout_seeds(3, "val", 2)
    train = a.train_dataloader()
    assert isinstance(train, DataLoader)
    batches = [a.expand(x) for x in train]
    assert sum(len(x["query"]) for x in batches) == 4
    assert batches[0]["x"].shape[1:] == (14, 256, 256)
    assert not set(_layouts(batches)) & set(eval_layout_seeds(3, "val", 2) + eval_layout_seeds(3, "test", 1))
    assert next(iter(a.val_dataloader()))["frame"].tolist() == [0, 9, 0, 9]
    w = a.class_weights
    assert w.shape == (10,) and torch.isfinite(w).all() and abs(float(w.mean()) - 1) < 1e-5
    labels = list(a.iter_train_labels())
    assert len(labels) == 2 and labels[0].shape == (256, 256)
