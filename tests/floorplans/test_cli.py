"""`semsight-bench floorplan` and `floorplan-stats` end to end through the CLI dispatcher."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from semsight_bench.cli import main
from semsight_bench.floorplans.procedural import generate_floorplan
from semsight_bench.floorplans.rplan import floorplan_to_rplan, write_rplan_png


def test_floorplan_procedural_png_and_npz(tmp_path, capsys):
    out, npz = tmp_path / "plan.png", tmp_path / "plan.npz"
    assert main(["floorplan", "--source", "procedural", "--seed", "3", "--out", str(out), "--npz",
                 str(npz)]) == 0
    img = cv2.imread(str(out), cv2.IMREAD_COLOR)
    assert img is not None and img.shape[0] >= 512 and img.shape[1] > 512  # x2 plan plus legend column
    arrays = np.load(npz)
    fp = generate_floorplan(3)
    assert arrays["labels"].dtype == np.uint8
    np.testing.assert_array_equal(arrays["labels"], fp.labels)
    np.testing.assert_array_equal(arrays["instances"], fp.instances)
    assert "procedural-000003" in capsys.readouterr().out


def test_floorplan_rplan_file(tmp_path):
    fp = generate_floorplan(4)
    src = write_rplan_png(tmp_path / "real.png", *floorplan_to_rplan(fp))
    npz = tmp_path / "real.npz"
    assert main(["floorplan", "--source", "rplan", "--path", str(src), "--out", str(tmp_path / "v.png"),
                 "--npz", str(npz)]) == 0
    np.testing.assert_array_equal(np.load(npz)["labels"], fp.labels)


def test_floorplan_stats_procedural(tmp_path, capsys):
    js = tmp_path / "s.json"
    assert main(["floorplan-stats", "--source", "procedural", "--count", "12", "--seed", "5", "--json",
                 str(js)]) == 0
    out = capsys.readouterr().out
    assert "plans: 12 (12 distinct)" in out and "bedroom" in out and "footprint corners" in out
    stats = json.loads(js.read_text())
    assert stats["plans"] == 12 and stats["front_doors_per_plan"]["min"] == 1


def test_floorplan_stats_rplan_dir(tmp_path, capsys):
    for seed in (1, 2):
        write_rplan_png(tmp_path / f"{seed}.png", *floorplan_to_rplan(generate_floorplan(seed)))
    assert main(["floorplan-stats", "--source", "rplan", "--path", str(tmp_path)]) == 0
    assert "plans: 2 (2 distinct)  sources: rplan=2" in capsys.readouterr().out


def test_floorplan_stats_compare_presets(tmp_path, capsys):
    """--compare: one column per preset, and --json keeps every column's statistics."""
    js = tmp_path / "cmp.json"
    assert main(["floorplan-stats", "--compare", "procedural-lifull", "procedural-corridor", "--count", "6",
                 "--json", str(js)]) == 0
    header = capsys.readouterr().out.splitlines()[0]
    assert "procedural-lifull" in header and "procedural-corridor" in header
    stats = json.loads(js.read_text())
    assert set(stats) == {"procedural-lifull", "procedural-corridor"}
    assert all(s["plans"] == 6 for s in stats.values())
    assert stats["procedural-lifull"] != stats["procedural-corridor"]


def test_floorplan_stats_preset(tmp_path):
    """--preset picks the plans: the default is lifull, corridor gives other plans."""
    js = {name: tmp_path / f"{name}.json" for name in ("default", "lifull", "corridor")}
    assert main(["floorplan-stats", "--count", "4", "--json", str(js["default"])]) == 0
    for name in ("lifull", "corridor"):
        assert main(["floorplan-stats", "--count", "4", "--preset", name, "--json", str(js[name])]) == 0
    stats = {name: json.loads(path.read_text()) for name, path in js.items()}
    assert stats["default"] == stats["lifull"] != stats["corridor"]


@pytest.mark.parametrize(
    "argv,message",
    [
        (["floorplan", "--source", "rplan", "--out", "x.png"], "--path: required with --source rplan"),
        (["floorplan", "--source", "rplan", "--path", "{tmp}/bad.png", "--out", "{tmp}/x.png"],
         "bad.png: not a PNG file"),
        (["floorplan", "--seed", "1", "--out", "{tmp}/x.jpg"], "expected a .png file name"),
        (["floorplan-stats", "--count", "0"], "--count: must be >= 1"),
        (["floorplan-stats", "--compare", "procedural-x"],
         "--compare procedural-x: expected procedural-lifull, procedural-corridor, r2v, rplan"
         " or a .json file"),
        (["floorplan-stats", "--preset", "x"], "--preset x: expected one of lifull, corridor"),
        (["floorplan-stats", "--source", "rplan", "--path", "{tmp}/nodir"], "file not found"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, argv, message):
    (tmp_path / "bad.png").write_bytes(b"not an image")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not (tmp_path / "x.png").exists()


def test_existing_output_survives_a_failed_run(tmp_path):
    out = tmp_path / "keep.png"
    out.write_bytes(b"previous")
    assert main(["floorplan", "--source", "rplan", "--path", str(tmp_path / "missing.png"), "--out",
                 str(out)]) == 2
    assert out.read_bytes() == b"previous"
