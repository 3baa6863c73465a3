"""The benchmark scripts run on tiny inputs (their agreement checks included) and print the harness's table:
a machine line, then a markdown table whose ratio column compares rows measured in the same run. No timing
is asserted; the harness's own arithmetic is.
"""

from __future__ import annotations

import importlib.util
import json
import re
import sys
from pathlib import Path
from types import ModuleType

import pytest

from tests.helpers import ROOT

BENCH = ROOT / "benchmarks"
RATIO = re.compile(r"^\d[\d,]*(\.\d+)?x$")


def _load(name: str) -> ModuleType:
    sys.path.insert(0, str(BENCH))
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _tables(out: str) -> list[tuple[list[str], list[list[str]]]]:
    """(header cells, row cells) of every markdown table in ``out``."""
    tables, block = [], []
    for line in [*out.splitlines(), ""]:
        if line.startswith("|"):
            block.append([c.strip() for c in line.strip().strip("|").split("|")])
        elif block:
            tables.append((block[0], block[2:]))  # block[1] is the |---| rule
            block = []
    return tables


def _check_report(out: str, every_row_compared: bool = False) -> list[list[str]]:
    """The machine line and a table with a ratio column; returns the rows of the last such table."""
    machine = [line for line in out.splitlines() if line.startswith("machine: ")]
    assert len(machine) == 1, out
    assert re.search(r"CPU .+, torch capability \w+, .+; torch \d[\w.+]*, \d+ torch threads, \d+ of \d+ CPUs",
                     machine[0]), machine[0]
    compared = [(h, rows) for h, rows in _tables(out) if h[-1].startswith("speed-up")]
    assert compared, out
    head, rows = compared[-1]
    ratios = [r[-1] for r in rows]
    assert all(all(RATIO.match(x.strip()) for x in cell.split(";")) for cell in ratios if cell), ratios
    assert any(cell and cell != "1.00x" for cell in ratios), ratios  # some row is compared with a baseline
    assert "1.00x" in ratios  # ... that was measured in the same run
    if every_row_compared:
        assert all(ratios), rows
    return rows


@pytest.mark.parametrize("name,argv", [
    ("bench_loss", ["--batch", "1", "--size", "24", "--repeats", "1", "--threads", "1"]),
    ("bench_upsample", ["--batch", "1", "--channels", "2", "--size-in", "4", "--size-out", "16",
                        "--repeats", "1", "--threads", "1"]),
    ("bench_step", ["--batch", "1", "--size", "64", "--steps", "1", "--repeats", "1", "--threads", "1"]),
])
def test_kernel_benchmarks_compare_every_row(name, argv, capsys):
    assert _load(name).main(argv) == 0
    _check_report(capsys.readouterr().out, every_row_compared=True)


def test_scoring_benchmark_compares_every_row(navigation_dataset, capsys):
    argv = ["--data", str(navigation_dataset), "--batch", "1", "--batches", "1", "--repeats", "1",
            "--threads", "1"]
    assert _load("bench_score").main(argv) == 0
    out = capsys.readouterr().out
    baseline_rows = _check_report(out, every_row_compared=True)  # the naive copy, then each baseline twice
    assert len(baseline_rows) == 7
    compared = [rows for head, rows in _tables(out) if head[-1].startswith("speed-up")]
    step_rows, pooled_rows, _ = compared
    assert len(step_rows) == 5 and sum(1 for r in step_rows if r[-1].strip()) == 4  # expansion stands alone
    assert len(pooled_rows) == 2 and all(r[-1].strip() for r in pooled_rows)  # pooled input: naive, then ours


def _r2v_plans(folder: Path) -> Path:
    """Two R2V files: a 400x300 apartment with three rooms and doors, and the same less its bedroom door."""
    walls = [(0, 0, 400, 0), (0, 300, 400, 300), (0, 0, 0, 300), (400, 0, 400, 300),
             (200, 0, 200, 300), (200, 150, 400, 150)]
    doors = [(200, 40, 200, 100), (200, 200, 200, 260), (60, 300, 120, 300)]
    rooms = [(50, 100, 150, 150, "living_room"), (250, 50, 350, 100, "bedroom"),
             (250, 200, 350, 250, "kitchen"), (60, 260, 120, 295, "entrance")]
    for name, ds in (("a.txt", doors), ("b.txt", doors[1:])):
        rows = [f"{x0}\t{y0}\t{x1}\t{y1}\twall\t1\t1\t" for x0, y0, x1, y1 in walls]
        rows += [f"{x0}\t{y0}\t{x1}\t{y1}\tdoor\t1\t1\t" for x0, y0, x1, y1 in ds]
        rows += [f"{x0}\t{y0}\t{x1}\t{y1}\t{c}\t1\t1\t" for x0, y0, x1, y1, c in rooms]
        (folder / name).write_text("\n".join(rows) + "\n")
    return folder


@pytest.mark.parametrize("name,argv", [
    ("bench_floorplans", ["--count", "2", "--repeats", "1", "--baseline-count", "1", "--no-pin"]),
    ("bench_sim", ["--layouts", "1", "--positions", "2", "--naive-positions", "1", "--naive-layouts", "1"]),
    ("bench_data", ["--layouts", "6", "--workers", "0", "--batch-size", "2", "--batches", "1",
                    "--naive-samples", "1", "--skip-streaming", "--skip-memory"]),
    ("bench_r2v", ["--naive-plans", "1"]),
])
def test_pipeline_benchmarks_print_the_table(name, argv, tmp_path, capsys):
    if name == "bench_r2v":
        argv = [*argv, "--r2v-dir", str(_r2v_plans(tmp_path))]
    assert _load(name).main(argv) == 0
    _check_report(capsys.readouterr().out)


@pytest.mark.slow
@pytest.mark.parametrize("name,argv", [
    ("bench_metrics", ["--samples", "1", "--naive-samples", "1"]),
    ("bench_nav", ["--episodes", "2", "--layouts", "1", "--max-steps", "10", "--naive-episodes", "1",
                   "--lockstep", "2", "--batch-size", "2", "--threads", "1"]),
    ("bench_train", ["--model", "ObservedOnly", "--size", "32", "--batch", "1", "--steps", "1",
                     "--warmup", "1", "--repeats", "1", "--threads", "1"]),
])
def test_slow_benchmarks_print_the_table(name, argv, capsys):
    assert _load(name).main(argv) == 0
    _check_report(capsys.readouterr().out)


def test_sensor_sweep_runs_on_the_validation_plans(navigation_dataset, capsys):
    argv = [str(navigation_dataset), "--ranges", "24,48", "--steps", "4", "--episodes", "2",
            "--max-steps", "20"]
    assert _load("sweep_sensor").main(argv) == 0
    out = capsys.readouterr().out
    assert out.count("machine: CPU ") == 1 and "val split" in out
    head, rows = _tables(out)[-1]
    assert head[:2] == ["range_px", "step_px"] and [r[0] for r in rows] == ["24", "48"]
    assert rows[0][2] != rows[1][2]  # the sensor really changed between the rows


# ----------------------------------------------------------------------------- the harness itself
def test_time_call_warms_up_then_times_each_round():
    harness = _load("harness")
    calls = []
    t = harness.time_call(lambda: calls.append(1) or 3, repeats=4, warmup=2, number=5, units=lambda n: n)
    assert len(calls) == 2 + 4 * 5 and len(t.wall) == len(t.cpu) == 4 and t.result == 3
    assert t.units == (15.0,) * 4  # 5 calls of 3 units each per round: times are per unit
    assert min(t.wall) == t.best <= t.median and t.spread >= 0


def test_time_items_divides_by_the_units_of_each_result():
    harness = _load("harness")
    t = harness.time_items(lambda n: n, [1, 2, 4], units=lambda n: n)
    assert t.units == (1.0, 2.0, 4.0) and len(t.wall) == 3


def test_table_ratios_follow_the_direction_of_the_unit():
    harness = _load("harness")
    table = harness.Table("step", ("n",))
    table.add("naive", 40.0, cells=(1,))
    table.add("other naive", 10.0, cells=(1,))
    table.add("fast", 4.0, baseline=("naive", "other naive"), cells=(1,))
    table.add("slow rate", 2.0, "plans/s", higher_is_better=True, cells=(1,))
    table.add("fast rate", 8.0, "plans/s", higher_is_better=True, baseline="slow rate", cells=(1,))
    table.add("alone", 1.0, cells=(1,))
    assert table.ratios("fast") == [10.0, 2.5] and table.ratio("fast rate") == 4.0
    assert table.ratio("naive") == 1.0 and table.ratio("alone") is None
    head, rows = _tables(table.render())[0]
    assert head == ["step", "n", "value", "unit", "baseline", "speed-up"]
    assert [r[-1] for r in rows] == ["1.00x", "1.00x", "10.0x; 2.50x", "1.00x", "4.00x", ""]
    assert rows[2][-2] == "naive; other naive"
    bad = harness.Table()
    bad.add("x", 1.0, baseline="missing")
    with pytest.raises(KeyError, match="no row 'missing'"):
        bad.ratio("x")


def test_table_names_a_single_baseline_in_the_header_and_timings_become_rows():
    harness = _load("harness")
    table = harness.Table()
    base = table.add_timing("naive", harness.Timing((0.010, 0.012, 0.014)))
    fast = table.add_timing("fast", harness.Timing((0.002,)), baseline="naive")
    rate = table.add_timing("rate", harness.Timing((0.5, 0.25)), rate="samples/s", units=2, best=True)
    assert base.value == pytest.approx(12.0) and base.spread == pytest.approx(2.0) and fast.spread is None
    assert rate.value == pytest.approx(8.0) and rate.higher_is_better
    head, _ = _tables(table.render())[0]
    assert head[-1] == "speed-up vs naive" and "±" in head


def test_numbers_are_formatted_without_exponents():
    harness = _load("harness")
    assert [harness.fmt(v) for v in (65550.0, 200.94, 17.071, 0.1224, 0.0001234, 0.0)] == [
        "65,550", "200.9", "17.07", "0.1224", "0.0001234", "0"]
    assert [harness.fmt_ratio(v) for v in (2.194, 36.42, 2699.4)] == ["2.19x", "36.4x", "2,699x"]


def test_results_tables_collects_small_files_and_prints_them(tmp_path, capsys):
    """`results_tables.py collect` keeps result.json (paths made relative), the training log and the
    navigation summaries; `table` prints every run's metrics in % with the headline's CI."""
    out = tmp_path / "out"
    run = out / "runs" / "PSP-seed0"
    (run / "logs").mkdir(parents=True)
    (run / "logs" / "metrics.csv").write_text("epoch,step,train/loss\n0,1,1.0\n")
    result = {"name": "PSP", "train_seconds": 12.3, "checkpoint": f"{run}/checkpoints/final.ckpt",
              "val_canvas_miou": 0.25, "val_canvas_miou_ci_low": 0.2, "val_canvas_miou_ci_high": 0.3,
              "val_inside_pa_relaxed": 0.5, "val_inside_relaxed_dropped": 0.3, "canvas_miou": 0.21}
    (run / "result.json").write_text(json.dumps(result))
    crossed = {**result, "name": "PSP (trained on main, tested on real)", "val_canvas_miou": 0.125,
               "key": {"test_data": "/elsewhere/plans/real-data"}}
    (run / "cross-real.json").write_text(json.dumps(crossed))
    for seed in (1, 2):
        (out / "runs" / f"Other-seed{seed}").mkdir(parents=True)
        (out / "runs" / f"Other-seed{seed}" / "result.json").write_text(
            json.dumps({**result, "name": "Other", "seed": seed}))
    (out / "results.md").write_text(f"- command: `benchmark --out {out} --set data.r2v_dir=/mnt/r2v`, 1/2\n")
    (out / "navigation").mkdir()
    steps = {"mean": 40.0, "low": 35.0, "high": 45.0}
    summary = {"policies": {"frontier": {"overall": {"steps": steps}},
                            "semsight": {"overall": {"steps": {**steps, "mean": 30.0},
                                                     "spl": {"mean": 0.5, "low": 0.4, "high": 0.6}}}},
               "paired_vs_frontier": {"semsight": {"steps_difference": {"mean": -10.0, "low": -14.0,
                                                                        "high": -6.0}}}}
    (out / "navigation" / "PSP-target.json").write_text(json.dumps({"summary": summary, "records": [1] * 9,
                                                                    "config": {"split": "test"}}))
    (out / "navigation" / "PSP-target.key.json").write_text("{}")
    dest = tmp_path / "docs" / "runs" / "x"
    tables = _load("results_tables")
    assert tables.main(["collect", str(out), str(dest)]) == 0
    kept = json.loads((dest / "PSP-seed0.json").read_text())
    assert kept["checkpoint"] == "runs/PSP-seed0/checkpoints/final.ckpt"
    assert (dest / "PSP-seed0.metrics.csv").is_file()
    assert not (dest / "navigation-PSP-target.key.json").exists()
    assert "records" not in json.loads((dest / "navigation-PSP-target.json").read_text())
    capsys.readouterr()
    assert tables.main(["table", str(dest), "--split", "val"]) == 0
    (head, rows), (nav_head, nav_rows) = _tables(capsys.readouterr().out)
    assert [r[0] for r in rows[:2]] == ["Other, seed 1", "Other, seed 2"]  # several seeds: each names its own
    rows = rows[2:]
    assert rows[0][:3] == ["PSP", "12", "25.0 [20.0, 30.0]"] and "50.0 (30.0)" in rows[0]
    assert rows[1][0] == "PSP (trained on main, tested on real)" and rows[1][2].startswith("12.5 ")
    kept_cross = json.loads((dest / "PSP-seed0.cross-real.json").read_text())
    assert kept_cross["checkpoint"].startswith("runs/") and kept_cross["key"]["test_data"] == "real-data"
    assert (dest / "results.md").read_text() == "- command: `benchmark --out . --set data.r2v_dir=r2v`, 1/2\n"
    assert nav_rows[1][1:6] == ["test", "semsight", "30.0 [35.0, 45.0]", "-10.0 [-14.0, -6.0]",
                                "50.0 [40.0, 60.0]"]  # each navigation row names its episodes' split
    assert tables.main(["table", str(dest), "--split", "test"]) == 0  # the test metrics are there too
    assert tables.main(["table", str(tmp_path / "docs"), "--split", "val"]) == 1
    only_nav = tmp_path / "nav"
    assert tables.main(["nav", str(out / "navigation" / "PSP-target.json"), "--dest", str(only_nav)]) == 0
    capsys.readouterr()
    assert tables.main(["table", str(only_nav)]) == 0
    assert [r[2] for r in _tables(capsys.readouterr().out)[0][1]] == ["frontier", "semsight"]
