"""Leak probe: box geometry with known answers, hand-made shards, and the script end to end on tiny data."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from semsight_bench import leak_probe as lp
from semsight_bench.dataset import format as fmt
from semsight_bench.dataset.generate import GenerateConfig, generate_dataset
from semsight_bench.errors import UserError
from semsight_bench.semantics import BEDROOM, OUTSIDE, WALL
from tests.helpers import ROOT

SCRIPT = ROOT / "benchmarks" / "leak_probe.py"
HAS_FRAME = "frame" in {f.name for f in dataclasses.fields(GenerateConfig)}
TINY_SIM = {"max_steps": 40, "frame_every": 4, "num_frames": 10}


def _script():
    spec = importlib.util.spec_from_file_location("leak_probe_script", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_engine_module_imports_no_torch_lightning_or_predictors():
    code = ("import sys, semsight_bench.leak_probe; "
            "print([m for m in ('torch', 'lightning', 'predictors', 'datamodules') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         check=True)
    assert out.stdout.strip() == "[]"


# ----------------------------------------------------------------------------------------- geometry
def test_mirror_through_the_centre_recovers_a_centred_box():
    true = np.array([16.0, 20.0, 48.0, 44.0])  # centred on the 64 x 64 canvas
    seen = np.array([[16.0, 20.0, 36.0, 34.0]])  # one corner of it, past the centre in both axes
    hull = lp.mirror_hull(seen, (32.0, 32.0), (64, 64))
    np.testing.assert_array_equal(hull[0], true)
    assert lp.box_iou(hull, true)[0] == 1.0
    assert lp.box_iou(seen, true)[0] == pytest.approx(20 * 14 / (32 * 24))
    assert lp.mirror_hull(seen, (60.0, 60.0), (64, 64))[0].tolist() == [16.0, 20.0, 64.0, 64.0]  # clipped
    empty = lp.mirror_hull(np.zeros((1, 4)), (32.0, 32.0), (64, 64))
    assert lp.box_area(empty)[0] == 0 and lp.box_iou(empty, true)[0] == 0


def test_bounding_box_and_pixel_counts():
    mask = np.zeros((10, 12), bool)
    mask[2:5, 3:9] = True
    box = lp.bounding_box(mask)
    assert box.tolist() == [2.0, 3.0, 5.0, 9.0]
    assert lp.bounding_box(np.zeros((4, 4), bool)).tolist() == [0.0] * 4
    table = lp._integral(mask)
    assert lp.pixels_in_box(table, box) == 18
    assert lp.pixels_in_box(table, np.array([0.0, 0.0, 3.4, 12.0])) == 6  # centres 2.5 in, 3.5 out
    assert lp.pixels_in_box(table, np.zeros(4)) == 0


def _offset_boxes(centre: tuple[float, float], n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Footprint boxes centred on ``centre`` and observed corner boxes that cross it in both axes."""
    rng = np.random.default_rng(seed)
    half = rng.uniform(10, 30, size=(n, 2))
    true = np.column_stack([centre[0] - half[:, 0], centre[1] - half[:, 1],
                            centre[0] + half[:, 0], centre[1] + half[:, 1]])
    past = rng.uniform(0.1, 0.9, size=(n, 2)) * half
    top, left = rng.random(n) < 0.5, rng.random(n) < 0.5
    obs = true.copy()
    obs[:, 2] = np.where(top, centre[0] + past[:, 0], obs[:, 2])
    obs[:, 0] = np.where(top, obs[:, 0], centre[0] - past[:, 0])
    obs[:, 3] = np.where(left, centre[1] + past[:, 1], obs[:, 3])
    obs[:, 1] = np.where(left, obs[:, 1], centre[1] - past[:, 1])
    return obs, true


def test_gain_grid_equals_the_direct_mirrored_iou():
    obs, true = _offset_boxes((60.0, 70.0), 25, seed=1)
    obs[3] = 0.0  # an empty observation gains nothing but counts
    rows, cols = np.array([0.0, 40.5, 60.0, 128.0]), np.array([10.0, 70.0, 99.25])
    grid = lp.gain_grid(obs, true, rows, cols, (128, 128))
    base = lp.box_iou(obs, true)
    for i, r in enumerate(rows):
        for j, c in enumerate(cols):
            direct = (lp.box_iou(lp.mirror_hull(obs, (r, c), (128, 128)), true) - base).mean()
            assert grid[i, j] == pytest.approx(direct, abs=1e-12)


def test_best_fixed_point_follows_a_constant_offset_of_the_placement():
    canvas = (128, 128)
    centre = (64.0 + 9.5, 64.0 - 6.25)  # between the coarse grid's points (4 px apart)
    obs, true = _offset_boxes(centre, 60, seed=2)
    point, gain = lp.best_fixed_point(obs, true, canvas)
    assert point == pytest.approx(centre, abs=0.15)
    perfect = float((1.0 - lp.box_iou(obs, true)).mean())  # the mirror through the true centre recovers all
    assert gain == pytest.approx(perfect, abs=0.01)
    at_canvas_centre = lp.gain_grid(obs, true, np.array([64.0]), np.array([64.0]), canvas)[0, 0]
    assert at_canvas_centre < gain - 0.2
    assert lp.best_fixed_point(obs, true, canvas) == (point, gain)  # deterministic


# ----------------------------------------------------------------------------------------- hand-made shards
def _layout(size: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """A centred building (rows 16-47, cols 20-43) and two frames: one corner explored, nothing."""
    labels = np.full((size, size), OUTSIDE, np.uint8)
    labels[16:48, 20:44] = WALL
    labels[18:46, 22:42] = BEDROOM
    explored = np.zeros((2, size, size), bool)
    explored[0, 10:36, 14:34] = True  # reaches outside too: only the building part counts
    return labels, explored


def _write_dataset(root: Path, layouts: dict[str, int]) -> Path:
    shards = []
    for split, n in layouts.items():
        if n == 0:
            continue
        labels, explored = _layout()
        data = fmt.ShardData(
            labels=np.stack([labels] * n), path=np.zeros((n, 2, 2), np.float32),
            frame_steps=np.tile(np.array([0, 1], np.int16), (n, 1)),
            explored=np.stack([fmt.pack_explored(explored)] * n),
            layout_ids=np.array([f"{split}-{i}" for i in range(n)]), seeds=np.arange(n, dtype=np.int64),
        )
        sha = fmt.write_shard(root / f"{split}-0000.npz", data)
        shards.append(fmt.ShardInfo(f"{split}-0000.npz", split, n, sha))
    fmt.write_manifest(root, fmt.Manifest(config={}, shards=shards))
    return root


def test_probe_on_hand_made_shards_gives_the_known_answer(tmp_path):
    root = _write_dataset(tmp_path, {"train": 3, "val": 2})
    result = lp.run_probe(root, "val", frames=[0, 1])
    m = result["mirror"]
    assert result["canvas"] == [64, 64] and result["layouts"] == {"train": 3, "val": 2}
    assert m["evaluated_frames"] == 4 and m["frames_without_building"] == 2
    base = 20 * 14 / (32 * 24)  # observed rows 16-35, cols 20-33 of the 32 x 24 footprint box
    assert m["observed_iou"] == pytest.approx(base / 2)
    assert m["centre"]["iou"] == pytest.approx(0.5) and m["centre"]["gain"] == pytest.approx((1 - base) / 2)
    assert m["best"]["point"] == pytest.approx([32.0, 32.0], abs=0.15)
    assert m["best"]["gain"] == pytest.approx(m["centre"]["gain"], abs=0.01)
    labels, explored = _layout()
    hidden = [(labels != OUTSIDE) & ~e for e in explored]
    assert m["centre"]["coverage"] == pytest.approx(hidden[0].sum() / (hidden[0].sum() + hidden[1].sum()))
    total = hidden[0].sum() + hidden[1].sum()
    assert m["observed_coverage"] == pytest.approx(hidden[0][16:36, 20:34].sum() / total)
    assert m["per_frame"]["centre_iou"] == pytest.approx([1.0, 0.0])
    spread = result["footprint"]["val"]
    assert spread["area_share"]["mean"] == pytest.approx(32 * 24 / 64**2) and spread["area_share"]["sd"] == 0
    assert spread["centre_offset_px"]["mean"] == 0


def test_bad_input_is_one_line_naming_the_file_and_exit_2(tmp_path, capsys):
    script = _script()
    root = _write_dataset(tmp_path / "data", {"train": 2, "val": 1, "test": 0})
    cases = [
        ([str(tmp_path / "missing")], "manifest.json"),
        ([str(root), "--split", "test", "--frames", "0-1"],
         "manifest.json: shards: split 'test' has no layouts"),
        ([str(root), "--frames", "0-5"], "train-0000.npz: frame_steps: frame 2 not recorded"),
        ([str(root), "--frames", "two"], "--frames"),
    ]
    for argv, expected in cases:
        assert script.main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert expected in err and len(err.splitlines()) == 1, err
    with pytest.raises(UserError, match="no layouts"):
        lp.run_probe(_write_dataset(tmp_path / "no-train", {"val": 1}), "val", [0])


def test_frames_text_and_parsing():
    script = _script()
    assert script.parse_frames("0-2,7, 5") == [0, 1, 2, 5, 7]
    assert script.frames_text([0, 1, 2, 5, 7]) == "0-2,5,7"
    for bad in ("", "3-1", "-1", "a"):
        with pytest.raises(UserError, match="--frames"):
            script.parse_frames(bad)


# ------------------------------------------------------------------------------------ tiny procedural data
def _generate(root: Path, kind: str | None) -> Path:
    extra = {"frame": {"kind": kind}} if HAS_FRAME and kind else {}
    config = GenerateConfig(source="procedural", layouts=12, layouts_per_shard=6, splits=(0.5, 0.25, 0.25),
                            sim=TINY_SIM, **extra)
    generate_dataset(config, root, progress=False)
    return root


@pytest.fixture(scope="module")
def centred_dir(tmp_path_factory) -> Path:
    return _generate(tmp_path_factory.mktemp("leak-centred"), "centred")


def test_script_end_to_end_on_centred_plans(centred_dir, tmp_path, capsys):
    script = _script()
    out = tmp_path / "probe.json"
    assert script.main([str(centred_dir), "--frames", "0-4", "--json", str(out)]) == 0
    table = capsys.readouterr().out
    assert "| hull with mirror, canvas centre |" in table and "| LayoutPrior |" in table
    result = json.loads(out.read_text())
    assert set(result) == {"dataset", "split", "frames", "canvas", "layouts", "mirror", "footprint", "priors"}
    m = result["mirror"]
    assert {"observed_iou", "observed_coverage", "centre", "best", "per_frame", "evaluated_frames"} <= set(m)
    for name in ("centre", "best"):
        assert {"point", "offset_from_centre", "iou", "gain", "coverage", "train_gain"} <= set(m[name])
        assert m[name]["gain"] > 0.1 and m[name]["coverage"] > m["observed_coverage"]
    assert result["frames"] == [0, 1, 2, 3, 4] and m["evaluated_frames"] == 5 * result["layouts"]["val"]
    assert set(result["footprint"]) == {"val", "train"}
    assert result["footprint"]["val"]["centre_offset_px"]["mean"] < 2.0  # centred placement
    priors = result["priors"]
    for name in ("FrequencyPrior", "LayoutPrior"):
        assert 0 <= priors[name]["pa"] <= 1 and 0 <= priors[name]["miou"] <= 1
    assert priors["inside_pixels"] > 0 and priors["fit_samples"] == 5 * result["layouts"]["train"]
    again = tmp_path / "again.json"
    assert script.main([str(centred_dir), "--frames", "0-4", "--no-priors", "--json", str(again)]) == 0
    assert json.loads(again.read_text())["mirror"] == m  # deterministic


@pytest.mark.skipif(not HAS_FRAME, reason="GenerateConfig has no frame field yet")
def test_robot_frame_leaves_nothing_for_a_fixed_point(centred_dir, tmp_path):
    robot = lp.run_probe(_generate(tmp_path / "robot", "robot"), "val")
    centred = lp.run_probe(centred_dir, "val")
    assert robot["mirror"]["best"]["gain"] <= 0.02
    assert centred["mirror"]["best"]["gain"] > robot["mirror"]["best"]["gain"] + 0.1
