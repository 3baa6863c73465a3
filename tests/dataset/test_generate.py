"""`semsight-bench generate`: format, splits, determinism, resume, fault handling, bad input."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from semsight_bench.cli import main
from semsight_bench.dataset import format as fmt
from semsight_bench.dataset.generate import GenerateConfig, generate_dataset, plan_shards, split_assignment
from semsight_bench.errors import UserError
from semsight_bench.floorplans.frame import FrameConfig
from semsight_bench.floorplans.procedural import ProceduralConfig
from semsight_bench.sim import SimConfig

TINY_SIM = SimConfig(max_steps=12, frame_every=4, num_frames=3).to_dict()


def tiny_config(**kw) -> GenerateConfig:
    base = dict(layouts=10, layouts_per_shard=2, seed=5, sim=TINY_SIM,
                procedural=dataclasses.asdict(ProceduralConfig()))
    base.update(kw)
    return GenerateConfig(**base)


def _bytes(d):
    return {p.name: p.read_bytes() for p in sorted(d.glob("*.npz"))}


def test_dataset_follows_the_format(tmp_path):
    generate_dataset(tiny_config(), tmp_path, progress=False)
    man = fmt.load_manifest(tmp_path)
    assert sum(s.layouts for s in man.shards) == 10
    assert np.isclose(sum(man.class_frequencies), 1.0)
    ids = {}
    for s in man.shards:
        shard = fmt.read_shard(tmp_path / s.file, sha256=s.sha256)
        assert shard.num_layouts == s.layouts
        assert shard.path.shape[1:] == (13, 2)
        assert shard.frame_steps.tolist() == [[4, 8, 12]] * s.layouts
        canvas = FrameConfig().canvas
        assert shard.labels.shape[1:] == (canvas, canvas)
        assert shard.explored.shape[1:] == (3, canvas, canvas // 8)
        assert np.all(shard.path[:, 0] == canvas // 2)  # the robot frame: every episode starts at the centre
        for lid in shard.layout_ids:
            assert lid not in ids, f"layout {lid} in two splits"
            ids[lid] = s.split
        # explored never shrinks from frame to frame
        ex = fmt.unpack_explored(shard.explored, canvas)
        assert np.all(ex[:, 1:] >= ex[:, :-1])
    assert set(ids.values()) == {"train", "val", "test"}
    assert not (tmp_path / ".progress.json").exists()


def test_split_assignment_fractions_and_disjointness():
    names = split_assignment(2000, (0.8, 0.1, 0.1), seed=0)
    assert [names.count(s) for s in ("train", "val", "test")] == [1600, 200, 200]
    tasks = plan_shards(GenerateConfig(layouts=103, layouts_per_shard=10))
    flat = [i for t in tasks for i in t.indices]
    assert sorted(flat) == list(range(103))


def test_same_command_twice_and_worker_count_give_identical_bytes(tmp_path):
    generate_dataset(tiny_config(), tmp_path / "a", workers=1, progress=False)
    generate_dataset(tiny_config(), tmp_path / "b", workers=2, progress=False)
    a, b = _bytes(tmp_path / "a"), _bytes(tmp_path / "b")
    assert a and a == b
    assert (tmp_path / "a/manifest.json").read_bytes() == (tmp_path / "b/manifest.json").read_bytes()


def test_interrupted_run_resumes_and_reuses_finished_shards(tmp_path):
    written = []

    def crash_after_two(name):
        written.append(name)
        if len(written) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        generate_dataset(tiny_config(), tmp_path, progress=False, on_shard=crash_after_two)
    assert not (tmp_path / "manifest.json").exists()
    report = generate_dataset(tiny_config(), tmp_path, progress=False)
    assert report.shards_reused == 2 and report.shards_written == report.shards_total - 2
    generate_dataset(tiny_config(), tmp_path / "ref", progress=False)
    assert _bytes(tmp_path) == _bytes(tmp_path / "ref")


def test_corrupt_and_missing_shards_are_regenerated(tmp_path):
    generate_dataset(tiny_config(), tmp_path, progress=False)
    good = _bytes(tmp_path)
    first, second = sorted(good)[:2]
    (tmp_path / first).write_bytes(good[first][:100])  # truncated
    (tmp_path / second).unlink()
    report = generate_dataset(tiny_config(), tmp_path, progress=False)
    assert report.shards_written == 2
    assert _bytes(tmp_path) == good


def test_changed_config_is_refused_and_overwrite_starts_again(tmp_path):
    generate_dataset(tiny_config(), tmp_path, progress=False)
    before = _bytes(tmp_path)
    with pytest.raises(UserError, match="different config.*seed"):
        generate_dataset(tiny_config(seed=6), tmp_path, progress=False)
    assert _bytes(tmp_path) == before  # nothing lost
    generate_dataset(tiny_config(seed=6), tmp_path, overwrite=True, progress=False)
    assert json.loads((tmp_path / "manifest.json").read_text())["config"]["seed"] == 6


def test_cli_generate_and_bad_input(tmp_path, capsys):
    out = tmp_path / "d"
    rc = main(["generate", "--layouts", "4", "--layouts-per-shard", "2", "--out", str(out), "--max-steps",
               "12", "--frame-every", "4", "--num-frames", "3", "--no-progress"])
    assert rc == 0 and (out / "manifest.json").is_file()
    assert "4 layouts" in capsys.readouterr().out
    rc = main(["generate", "--layouts", "4", "--out", str(out), "--splits", "0.5,0.5", "--no-progress"])
    assert rc == 2 and "--splits" in capsys.readouterr().err
    rc = main(["generate", "--layouts", "4", "--out", str(tmp_path / "e"), "--step-px", "-1",
               "--no-progress"])
    assert rc == 2 and "step_px" in capsys.readouterr().err
    rc = main(["generate", "--source", "rplan", "--out", str(tmp_path / "f"), "--no-progress"])
    assert rc == 2 and "--rplan-dir" in capsys.readouterr().err
    rc = main(["generate", "--layouts", "2", "--splits", "1,1,0", "--out", str(tmp_path / "j"), "--jitter",
               "8", "--max-steps", "4", "--frame-every", "2", "--num-frames", "2", "--no-progress"])
    assert rc == 0
    assert json.loads((tmp_path / "j/manifest.json").read_text())["config"]["frame"] == {
        "kind": "robot", "canvas": 512, "jitter": 8}
    rc = main(["generate", "--layouts", "2", "--out", str(tmp_path / "k"), "--frame", "centred", "--jitter",
               "8", "--no-progress"])
    assert rc == 2 and "only the robot frame is jittered" in capsys.readouterr().err


def test_rplan_source_reports_bad_files_by_name(tmp_path, capsys):
    from semsight_bench.floorplans.procedural import generate_floorplan
    from semsight_bench.floorplans.rplan import floorplan_to_rplan, write_rplan_png

    src = tmp_path / "rplan"
    src.mkdir()
    for i in range(3):
        codes, inst = floorplan_to_rplan(generate_floorplan(i))
        write_rplan_png(src / f"{i}.png", codes, inst)
    (src / "9.png").write_bytes(b"not a png at all")
    args = ["generate", "--source", "rplan", "--rplan-dir", str(src), "--out", str(tmp_path / "o"),
            "--layouts-per-shard", "1", "--max-steps", "12", "--frame-every", "4", "--num-frames", "3",
            "--no-progress"]
    assert main(args) == 2
    assert "9.png" in capsys.readouterr().err and not (tmp_path / "o" / "manifest.json").exists()
    assert main(args + ["--skip-bad"]) == 0
    err = capsys.readouterr().err
    assert "9.png" in err
    man = fmt.load_manifest(tmp_path / "o")
    assert sum(s.layouts for s in man.shards) == 3
    assert any(p.endswith("9.png") for p in man.config["skipped_files"])
