"""The frame: trimming, placement, the robot frame's start at the centre, navigation episodes re-placed."""

from __future__ import annotations

import json

import numpy as np
import pytest

from datamodules import ExplorationDataModule
from semsight_bench import semantics as sem
from semsight_bench.dataset import format as fmt
from semsight_bench.dataset.generate import (
    GenerateConfig,
    explore_in_frame,
    generate_dataset,
    split_assignment,
)
from semsight_bench.errors import UserError
from semsight_bench.floorplans.frame import FrameConfig, footprint_box, frame_of, on_canvas, paste, trim
from semsight_bench.floorplans.procedural import generate_floorplan
from semsight_bench.floorplans.types import Floorplan
from semsight_bench.navigation import NavigationConfig, run_navigation
from semsight_bench.navigation.episodes import EpisodeList, make_episodes
from semsight_bench.sim import SimConfig

SIM = SimConfig(max_steps=30, frame_every=10, num_frames=3)


def _box_plan(h: int = 20, w: int = 30) -> Floorplan:
    labels = np.full((64, 64), sem.OUTSIDE, np.uint8)
    labels[10 : 10 + h, 5 : 5 + w] = sem.WALL
    labels[11 : 9 + h, 6 : 4 + w] = sem.LIVING_ROOM
    inst = (labels == sem.LIVING_ROOM).astype(np.int32)
    return Floorplan(labels, inst, "test", "box")


def test_trim_cuts_to_the_footprint_and_paste_puts_it_back():
    plan = _box_plan()
    t = trim(plan)
    assert t.shape == (20, 30)
    back = paste(t, 64, (10, 5))
    assert np.array_equal(back.labels, plan.labels) and np.array_equal(back.instances, plan.instances)
    with pytest.raises(ValueError, match="off the 64 px canvas"):
        paste(t, 64, (50, 5))


def test_frame_config_rejects_bad_values():
    with pytest.raises(UserError, match="frame.kind"):
        FrameConfig.from_dict({"kind": "random"})
    with pytest.raises(UserError, match="frame.canvas"):
        FrameConfig.from_dict({"canvas": 100})
    with pytest.raises(UserError, match="unknown key"):
        FrameConfig.from_dict({"size": 256})
    with pytest.raises(UserError, match=r"frame.jitter: must be an integer in \[0, canvas / 4 = 128\]"):
        FrameConfig.from_dict({"jitter": 129})
    with pytest.raises(UserError, match="only the robot frame is jittered"):
        FrameConfig.from_dict({"kind": "centred", "jitter": 8})
    assert FrameConfig().to_dict() == {"kind": "robot", "canvas": 512}  # unjittered manifests unchanged
    assert FrameConfig.from_dict({"jitter": 64}).to_dict() == {"kind": "robot", "canvas": 512, "jitter": 64}


def test_jittered_robot_frame_translates_the_same_episode():
    """The placement-invariance frame: the same start, heading and trajectory as the robot frame, shifted by
    at most the jitter per axis, the footprint still on the canvas."""
    plan = generate_floorplan(3)
    shifts = set()
    for seed in range(6):
        placed_a, ep_a = explore_in_frame(plan, SIM, FrameConfig(), seed=seed)
        placed_b, ep_b = explore_in_frame(plan, SIM, FrameConfig(jitter=64), seed=seed)
        d = np.array(footprint_box(placed_b.labels)[:2]) - np.array(footprint_box(placed_a.labels)[:2])
        assert np.abs(d).max() <= 64
        shifts.add(tuple(int(x) for x in d))
        assert np.allclose(ep_b.path - ep_a.path, d, atol=1e-3)
        assert np.array_equal(np.roll(ep_a.explored, tuple(d), axis=(1, 2)), ep_b.explored)
        assert (placed_b.labels != sem.OUTSIDE).sum() == (placed_a.labels != sem.OUTSIDE).sum()
    assert len(shifts) == 6  # a different placement per episode seed


def test_robot_frame_puts_the_start_at_the_centre_and_is_translation_invariant():
    plan = generate_floorplan(3)
    big, small = FrameConfig(canvas=512), FrameConfig(canvas=496)
    placed_a, ep_a = explore_in_frame(plan, SIM, big, seed=11)
    placed_b, ep_b = explore_in_frame(plan, SIM, small, seed=11)
    assert tuple(ep_a.path[0]) == (256, 256) and tuple(ep_b.path[0]) == (248, 248)
    # the same episode on two canvases: the same trajectory relative to the start, the same explored cells
    assert np.allclose(ep_a.path - 256, ep_b.path - 248, atol=1e-3)
    ra, ca = footprint_box(placed_a.labels)[:2]
    rb, cb = footprint_box(placed_b.labels)[:2]
    assert (ra - rb, ca - cb) == (8, 8)
    assert ep_a.explored.sum() == ep_b.explored.sum()


def test_centred_frame_centres_the_footprint_box():
    frame = FrameConfig(kind="centred", canvas=256)
    placed, _ = explore_in_frame(generate_floorplan(4), SIM, frame, seed=0)
    r0, c0, r1, c1 = footprint_box(placed.labels)
    assert abs((r0 + r1) / 2 - 128) <= 1 and abs((c0 + c1) / 2 - 128) <= 1


def test_robot_frame_refuses_a_plan_wider_than_half_the_canvas():
    with pytest.raises(UserError, match="exceeds the frame's max_extent 128"):
        explore_in_frame(generate_floorplan(0), SIM, FrameConfig(canvas=256), seed=0)


def test_dataset_records_its_frame_and_split_counts(tmp_path):
    cfg = GenerateConfig(layouts=6, layouts_per_shard=3, splits=(2, 1, 3), sim=SIM.to_dict())
    generate_dataset(cfg, tmp_path, progress=False)
    man = fmt.load_manifest(tmp_path)
    assert man.config["frame"] == {"kind": "robot", "canvas": 512}
    assert [sum(s.layouts for s in man.shards if s.split == k) for k in fmt.SPLITS] == [2, 1, 3]
    assert split_assignment(10, (5, 2, 3), 0).count("test") == 3
    with pytest.raises(UserError, match="splits"):
        GenerateConfig(layouts=6, splits=(2, 2, 3)).validate()


def test_navigation_episodes_each_start_at_the_centre_of_their_own_placement():
    frame = FrameConfig()
    plans = [on_canvas(generate_floorplan(s), frame) for s in (1, 2)]
    eps = make_episodes(plans, 6, 0, SIM, max_steps=40, frame=frame)
    assert all(e.start == frame.centre for e in eps.episodes)
    assert len({e.offset for e in eps.episodes}) > 1
    for e in eps.episodes:
        labels = e.plan(plans).labels
        assert sem.traversable_mask(labels[e.start]) and (labels == e.target).any()
        assert (labels != sem.OUTSIDE).sum() == (plans[e.layout_index].labels != sem.OUTSIDE).sum()
    again = EpisodeList.from_json(eps.to_json())
    assert [e.offset for e in again.episodes] == [e.offset for e in eps.episodes]
    again.check_plans(plans)
    centred = make_episodes(plans, 6, 0, SIM, max_steps=40)
    assert all(e.offset == (0, 0) for e in centred.episodes)


def test_a_dataset_without_a_frame_is_refused_by_every_reader(tmp_path):
    """One rule for datasets written before frames: streaming, navigation and the report refuse them the
    same way (naming the file and the field) instead of guessing a placement."""
    assert frame_of({"frame": {"kind": "centred", "canvas": 256}}) == FrameConfig(kind="centred", canvas=256)
    with pytest.raises(UserError, match=r"old/manifest.json: config.frame is missing"):
        frame_of({"sim": {}}, "old/manifest.json")
    cfg = GenerateConfig(layouts=3, seed=0, splits=(1, 1, 1), layouts_per_shard=3,
                         sim={"max_steps": 12, "frame_every": 4, "num_frames": 3},
                         frame={"kind": "centred", "canvas": 256})
    generate_dataset(cfg, tmp_path, workers=1)
    manifest = tmp_path / "manifest.json"
    raw = json.loads(manifest.read_text())
    del raw["config"]["frame"]
    manifest.write_text(json.dumps(raw))
    dm = ExplorationDataModule(data_dir=str(tmp_path), seed=0, batch_size=1, num_workers=0)
    with pytest.raises(UserError, match="config.frame is missing"):
        dm.stream_spec()
    with pytest.raises(UserError, match="config.frame is missing"):
        run_navigation(tmp_path, "val", NavigationConfig(episodes=1, max_steps=5, policies=("frontier",)))
    raw["config"]["frame"] = {"kind": "robot", "canvas": 256, "jitter": 8}
    manifest.write_text(json.dumps(raw))
    with pytest.raises(UserError, match="config.frame.jitter is 8: a jittered dataset"):
        run_navigation(tmp_path, "val", NavigationConfig(episodes=1, max_steps=5, policies=("frontier",)))
