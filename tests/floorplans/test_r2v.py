"""R2V annotation loader: synthetic plan files written here, plus a sample of the real set when present."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from semsight_bench import semantics as sem
from semsight_bench.cli import main
from semsight_bench.errors import UserError
from semsight_bench.floorplans.frame import footprint_size
from semsight_bench.floorplans.r2v import (
    CANVAS_STEP,
    DOOR_PX,
    MAX_EXTENT,
    iter_r2v,
    list_r2v_files,
    load_r2v,
    parse_r2v,
    select_floor,
)
from tests.helpers import real_r2v_dir

R2V_ROOT = real_r2v_dir()  # $SEMSIGHT_R2V_DIR, else the development copy (tests/helpers.py)
needs_r2v = pytest.mark.skipif(R2V_ROOT is None,
                               reason="R2V annotations not available (set SEMSIGHT_R2V_DIR)")

# A 400x300 apartment: living room on the left, bedroom (top right) and kitchen (bottom right).
WALLS = [
    (0, 0, 400, 0), (0, 300, 400, 300), (0, 0, 0, 300), (400, 0, 400, 300),  # exterior
    (200, 0, 200, 300), (200, 150, 400, 150),  # interior
]
DOORS = [(200, 40, 200, 100), (200, 200, 200, 260), (60, 300, 120, 300)]  # bedroom, kitchen, front door
SCALE = DOOR_PX / 60  # every door row is 60 file px: the plan's scale in px per file px
ROOMS = [(50, 100, 150, 150, "living_room"), (250, 50, 350, 100, "bedroom"), (250, 200, 350, 250, "kitchen")]
ENTRANCE = [(60, 260, 120, 295, "entrance")]


def write_plan(path: Path, walls=WALLS, doors=DOORS, rooms=ROOMS, icons=ENTRANCE, extra: str = "") -> Path:
    """Write an R2V-format file (tab-separated, trailing tab as in the real files)."""
    rows = [f"{x0}\t{y0}\t{x1}\t{y1}\twall\t1\t1\t" for x0, y0, x1, y1 in walls]
    rows += [f"{x0}\t{y0}\t{x1}\t{y1}\tdoor\t1\t1\t" for x0, y0, x1, y1 in doors]
    rows += [f"{x0}\t{y0}\t{x1}\t{y1}\t{c}\t1\t1\t" for x0, y0, x1, y1, c in list(rooms) + list(icons)]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(rows) + "\n" + extra)
    return path


def room_classes(plan) -> set[int]:
    return set(np.unique(plan.labels).tolist()) & set(sem.ROOM_CLASSES)


def classes_of(plan) -> set[str]:
    return {sem.CLASS_NAMES[c] for c in room_classes(plan)}


def px(plan, x: float, y: float) -> tuple[int, int]:
    """(row, col) of file point (x, y) of the 400x300 test plan, whose wall box is centred on its canvas."""
    half = plan.shape[0] / 2
    return int(half + (y - 150) * plan.meta["scale"]), int(half + (x - 200) * plan.meta["scale"])


def test_simple_plan(tmp_path):
    path = write_plan(tmp_path / "sub" / "plan.txt")
    plan = load_r2v(path, root=tmp_path)
    assert plan.id == "sub/plan" and plan.source == "r2v"
    assert plan.shape[0] == plan.shape[1] and plan.shape[0] % CANVAS_STEP == 0
    assert classes_of(plan) == {"living_room", "bedroom", "kitchen"}
    assert len(plan.rooms) == 3
    fronts = [d for d in plan.doors if d.cls == sem.ENTRANCE_DOOR]
    assert len(fronts) == 1 and plan.meta["front_door_rule"] == "entrance"
    assert sum(d.cls == sem.DOORWAY for d in plan.doors) == 2
    assert all(DOOR_PX - 2 <= max(d.bbox[2] - d.bbox[0], d.bbox[3] - d.bbox[1]) <= DOOR_PX
               for d in plan.doors)
    # the front door touches the outside; the border is outside; exterior walls are 3 px, interior 2 px
    r0, c0, r1, c1 = fronts[0].bbox
    assert (plan.labels[r1: r1 + 1, c0:c1] == sem.OUTSIDE).all()
    assert (plan.labels[0] == sem.OUTSIDE).all() and (plan.labels[:, -1] == sem.OUTSIDE).all()
    col = plan.labels[:, px(plan, 150, 0)[1]]
    assert np.diff(np.nonzero(col == sem.WALL)[0][:4]).tolist()[:2] == [1, 1]  # top exterior wall: 3 rows
    mid = plan.labels[px(plan, 0, 120)[0], :]  # through the living room and the bedroom, below its door
    inner = np.nonzero(mid == sem.WALL)[0]
    runs = np.split(inner, np.nonzero(np.diff(inner) > 1)[0] + 1)
    assert [len(r) for r in runs] == [3, 2, 3]
    assert load_r2v(path, root=tmp_path).labels.tobytes() == plan.labels.tobytes()  # deterministic


def _scaled(rows, k: float):
    """Rows with every coordinate times ``k`` (the plan drawn at another image resolution)."""
    return [tuple(v * k for v in r[:4]) + tuple(r[4:]) for r in rows]


def _shortened(segments, k: float):
    """Segments shortened to ``k`` times their length about their midpoints (same place, narrower doors)."""
    out = []
    for x0, y0, x1, y1 in segments:
        cx, cy, hx, hy = (x0 + x1) / 2, (y0 + y1) / 2, k * (x1 - x0) / 2, k * (y1 - y0) / 2
        out.append((cx - hx, cy - hy, cx + hx, cy + hy))
    return out


def test_scale_rule_doors_set_the_scale(tmp_path):
    plan = load_r2v(write_plan(tmp_path / "p.txt"))
    assert plan.meta["scale"] == pytest.approx(SCALE)
    inside = np.nonzero(plan.labels != sem.OUTSIDE)
    h = inside[0].max() - inside[0].min() + 1
    w = inside[1].max() - inside[1].min() + 1
    assert abs(w / h - 4 / 3) < 0.05
    assert abs(w - 400 * SCALE) <= 3
    assert plan.meta["footprint_extent"] == max(h, w) == max(footprint_size(plan.labels))
    assert inside[0].min() >= 5 and inside[1].min() >= 5  # outside all round, so the border floods
    assert plan.shape[0] == CANVAS_STEP * -(-(400 * SCALE + 16) // CANVAS_STEP)  # extent + 2 x 8, rounded up
    # the image's own resolution does not matter: the same plan drawn twice as large converts the same
    big = load_r2v(write_plan(tmp_path / "big.txt", _scaled(WALLS, 2), _scaled(DOORS, 2), _scaled(ROOMS, 2),
                              _scaled(ENTRANCE, 2)))
    assert np.array_equal(big.labels, plan.labels) and big.meta["scale"] == pytest.approx(SCALE / 2)
    # the median door sets it, degenerate door rows are ignored
    doors = DOORS + [(300, 150, 340, 150), (200, 180, 200, 300), (60, 0, 61, 0)]  # 40, 120 and 1 file px
    assert load_r2v(write_plan(tmp_path / "d.txt", doors=doors)).meta["scale"] == pytest.approx(SCALE)


def test_plan_without_usable_door_rows_is_refused(tmp_path):
    with pytest.raises(UserError, match=r"p\.txt: no door rows to set the physical scale from"):
        load_r2v(write_plan(tmp_path / "p.txt", doors=[]))
    with pytest.raises(UserError, match=r"q\.txt: no usable door rows \(all 2 shorter than 4 px\)"):
        load_r2v(write_plan(tmp_path / "q.txt", doors=[(200, 40, 200, 42), (60, 300, 60, 300)]))


def test_extent_over_max_extent_is_refused(tmp_path):
    path = write_plan(tmp_path / "p.txt")
    extent = load_r2v(path).meta["footprint_extent"]
    assert extent <= MAX_EXTENT and load_r2v(path, max_extent=extent).meta["footprint_extent"] == extent
    refusal = rf"p\.txt: extent {extent} px at physical scale exceeds max_extent 50$"
    with pytest.raises(UserError, match=refusal):
        load_r2v(path, max_extent=50)
    # a plan whose doors are small for its size is large at physical scale: it takes no max_extent
    small_doors = write_plan(tmp_path / "s.txt", doors=_shortened(DOORS, 0.25))
    with pytest.raises(UserError, match=rf"extent \d+ px at physical scale exceeds max_extent {MAX_EXTENT}"):
        load_r2v(small_doors)
    assert load_r2v(small_doors, max_extent=None).meta["footprint_extent"] > MAX_EXTENT
    out = dict(iter_r2v(tmp_path, max_extent=50))
    assert all(isinstance(r, str) and "exceeds max_extent 50" in r for r in out.values()) and len(out) == 2
    assert all(not isinstance(r, str) for r in dict(iter_r2v(tmp_path, max_extent=None)).values())
    for bad in (0, -3, 1.5, True, "192"):
        with pytest.raises(UserError, match="max_extent must be a positive whole number of px"):
            load_r2v(path, max_extent=bad)


def test_leaking_walls_are_refused(tmp_path):
    walls = [w for w in WALLS if w != (400, 0, 400, 300)]
    with pytest.raises(UserError, match=r"p\.txt: walls leak"):
        load_r2v(write_plan(tmp_path / "p.txt", walls=walls))
    with pytest.raises(UserError, match="walls leak"):
        load_r2v(write_plan(tmp_path / "q.txt", walls=[(0, 0, 400, 0), (0, 0, 0, 300)]))


def test_region_without_label_is_living_room(tmp_path):
    rooms = [r for r in ROOMS if r[4] != "kitchen"]
    plan = load_r2v(write_plan(tmp_path / "p.txt", rooms=rooms))
    assert classes_of(plan) == {"living_room", "bedroom"}
    assert plan.labels[px(plan, 300, 225)] == sem.LIVING_ROOM  # the former kitchen (bottom right)


def test_two_labels_in_one_region_split_by_nearest_box(tmp_path):
    rooms = ROOMS + [(20, 230, 80, 280, "kitchen")]
    plan = load_r2v(write_plan(tmp_path / "p.txt", rooms=rooms))
    assert classes_of(plan) == {"living_room", "bedroom", "kitchen"}
    left = plan.labels[:, :px(plan, 200, 0)[1]]
    assert (left == sem.KITCHEN).any() and (left == sem.LIVING_ROOM).any()
    assert len([r for r in plan.rooms if r.cls == sem.KITCHEN]) == 2


def test_no_entrance_uses_exterior_door_onto_living_room(tmp_path):
    with_ent = load_r2v(write_plan(tmp_path / "a.txt"))
    plan = load_r2v(write_plan(tmp_path / "b.txt", icons=[]))
    assert plan.meta["front_door_rule"] == "exterior_door_onto_living"
    assert np.array_equal(plan.labels == sem.ENTRANCE_DOOR, with_ent.labels == sem.ENTRANCE_DOOR)


def test_no_exterior_door_opens_the_living_room_wall(tmp_path):
    plan = load_r2v(write_plan(tmp_path / "p.txt", doors=DOORS[:2], icons=[]))
    assert plan.meta["front_door_rule"] == "exterior_wall_opening"
    front = plan.labels == sem.ENTRANCE_DOOR
    assert front.any() and plan.labels[np.nonzero(front)[0], :].any()


def test_door_off_any_wall_cuts_nothing(tmp_path):
    base = load_r2v(write_plan(tmp_path / "a.txt"))
    plan = load_r2v(write_plan(tmp_path / "b.txt", doors=DOORS + [(50, 200, 120, 200)]))
    assert np.array_equal(base.labels, plan.labels)


def test_missing_door_is_inferred_once_or_refused(tmp_path):
    path = write_plan(tmp_path / "p.txt", doors=[DOORS[0], DOORS[2]])  # no door into the kitchen
    plan = load_r2v(path)
    assert plan.meta["inferred_doors"] == 1 and "kitchen" in classes_of(plan)
    with pytest.raises(UserError, match="not reachable from the front door: kitchen"):
        load_r2v(path, max_inferred_doors=0)


def test_doorless_closet_is_exempt_and_doorless_void_is_wall(tmp_path):
    walls = WALLS + [(0, 60, 40, 60), (40, 0, 40, 60)]  # a closet in the living room's top-left corner
    plan = load_r2v(write_plan(tmp_path / "a.txt", walls=walls, rooms=ROOMS + [(5, 10, 30, 40, "closet")]))
    assert "storage" in classes_of(plan)
    void = load_r2v(write_plan(tmp_path / "b.txt", walls=walls))
    assert "storage" not in classes_of(void) and void.meta["voids_filled"] == 1
    assert void.labels[px(void, 20, 30)] == sem.WALL  # the closet's place


@pytest.mark.parametrize("row, match", [
    ("1\t2\t3\twall\n", r"p\.txt:\d+: expected"),
    ("1\tx\t3\t4\twall\t1\t1\n", r"p\.txt:\d+: coordinates must be numbers"),
    ("1\t2\t3\t4\tsofa\t1\t1\n", r"p\.txt:\d+: unknown category 'sofa'"),
])
def test_malformed_rows_name_file_and_line(tmp_path, row, match):
    path = write_plan(tmp_path / "p.txt", extra=row)
    line = len(path.read_text().splitlines())
    with pytest.raises(UserError, match=match) as err:
        load_r2v(path)
    assert f"p.txt:{line}:" in str(err.value)


def test_missing_file_and_no_walls(tmp_path):
    with pytest.raises(UserError, match="file not found"):
        load_r2v(tmp_path / "nope.txt")
    with pytest.raises(UserError, match="no wall rows"):
        load_r2v(write_plan(tmp_path / "p.txt", walls=[], doors=[]))


def _shift(rows, dx):
    return [(r[0] + dx, r[1], r[2] + dx, r[3], *r[4:]) for r in rows]


def test_multi_floor_keeps_the_entrance_floor_or_refuses(tmp_path):
    walls = WALLS + _shift(WALLS, 700)
    doors = DOORS + _shift(DOORS, 700)
    upstairs = [(250, 200, 350, 250, "bathroom")]
    rooms = ROOMS + _shift(upstairs, 700)
    stairs = [(720, 20, 780, 80, "stairs")]
    plan = load_r2v(write_plan(tmp_path / "a.txt", walls=walls, doors=doors, rooms=rooms,
                               icons=ENTRANCE + stairs))
    assert plan.meta["floors"] == 2 and classes_of(plan) == {"living_room", "bedroom", "kitchen"}
    single = load_r2v(write_plan(tmp_path / "b.txt"))
    assert np.array_equal(plan.labels, single.labels)  # the kept floor is drawn on its own canvas
    with pytest.raises(UserError, match="multi-floor"):
        load_r2v(write_plan(tmp_path / "c.txt", walls=walls, doors=doors, rooms=rooms, icons=stairs))
    rows, n = select_floor(parse_r2v(tmp_path / "a.txt"), tmp_path / "a.txt")
    assert n == 2 and len(rows.walls) == len(WALLS)


def test_list_and_iterate(tmp_path):
    write_plan(tmp_path / "b" / "2.txt")
    write_plan(tmp_path / "a" / "1.txt")
    write_plan(tmp_path / "a" / "bad.txt", walls=[(0, 0, 10, 0)])
    files = list_r2v_files(tmp_path)
    assert [f.relative_to(tmp_path).as_posix() for f in files] == ["a/1.txt", "a/bad.txt", "b/2.txt"]
    out = list(iter_r2v(tmp_path))
    assert [isinstance(r, str) for _, r in out] == [False, True, False]
    assert out[0][1].id == "a/1" and "bad.txt" in out[1][1]
    with pytest.raises(UserError, match="no .txt plan files"):
        list_r2v_files(_empty(tmp_path))


def _empty(tmp_path: Path) -> Path:
    d = tmp_path / "empty"
    d.mkdir()
    return d


def test_floorplan_cli_on_synthetic_file(tmp_path, capsys):
    path = write_plan(tmp_path / "p.txt")
    out, npz = tmp_path / "v.png", tmp_path / "v.npz"
    assert main(["floorplan", "--source", "r2v", "--path", str(path), "--out", str(out),
                 "--npz", str(npz)]) == 0
    assert out.is_file() and np.load(npz)["labels"].shape == load_r2v(path).shape
    assert main(["floorplan", "--source", "r2v", "--out", str(out)]) == 2
    assert "--path: required with --source r2v" in capsys.readouterr().err


# ------------------------------------------------------------------------------------ the real data
def _sample(n: int = 30) -> list[Path]:
    files = list_r2v_files(R2V_ROOT)
    return files[:: max(1, len(files) // n)][:n]


@needs_r2v
def test_real_sample_classes_match_the_annotation():
    accepted = 0
    for path, result in iter_r2v(R2V_ROOT, _sample()):
        if isinstance(result, str):
            assert result.startswith(str(path)) and "\n" not in result
            continue
        accepted += 1
        rows, _ = select_floor(parse_r2v(path), path)
        mapped = set(rows.room_classes.tolist())
        present = room_classes(result)
        assert present <= mapped | {sem.LIVING_ROOM}, path  # living_room: the default of unlabelled regions
        if mapped:
            assert len(mapped & present) >= 0.9 * len(mapped), path
        assert (result.labels == sem.ENTRANCE_DOOR).any()
        assert result.id == path.relative_to(R2V_ROOT).with_suffix("").as_posix()
    assert accepted >= 0.8 * len(_sample())


@needs_r2v
def test_real_sample_at_physical_scale():
    """Openings are door-sized (median DOOR_PX); without a limit only the extent refusals differ."""
    limited = dict(iter_r2v(R2V_ROOT, _sample()))
    unlimited = dict(iter_r2v(R2V_ROOT, _sample(), max_extent=None))
    widths = []
    for path, result in unlimited.items():
        if isinstance(result, str):
            assert limited[path] == result
            continue
        extent = result.meta["footprint_extent"]
        assert extent == max(footprint_size(result.labels)) and result.shape[0] >= extent + 8
        if extent > MAX_EXTENT:
            assert limited[path] == (f"{path}: extent {extent} px at physical scale exceeds "
                                     f"max_extent {MAX_EXTENT}")
        else:
            assert np.array_equal(limited[path].labels, result.labels)
        widths += [max(d.bbox[2] - d.bbox[0], d.bbox[3] - d.bbox[1])
                   for d in result.doors if d.cls == sem.DOORWAY]
    assert DOOR_PX - 2 <= np.median(widths) <= DOOR_PX + 2


@needs_r2v
def test_real_floorplan_cli_end_to_end(tmp_path):
    path = _sample()[0]
    npz = tmp_path / "v.npz"
    assert main(["floorplan", "--source", "r2v", "--path", str(path), "--r2v-dir", str(R2V_ROOT),
                 "--out", str(tmp_path / "v.png"), "--npz", str(npz)]) == 0
    data = np.load(npz)
    assert data["labels"].dtype == np.uint8 and data["labels"].shape[0] == data["labels"].shape[1]
    assert np.array_equal(data["labels"], load_r2v(path, R2V_ROOT).labels)


@needs_r2v
def test_real_generate_skip_bad_end_to_end(tmp_path, capsys):
    from semsight_bench.dataset import format as fmt

    src = tmp_path / "r2v"
    good = [p for p, r in iter_r2v(R2V_ROOT, _sample(12)) if not isinstance(r, str)][:8]
    for p in good:
        dst = src / p.relative_to(R2V_ROOT)
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(p, dst)
    write_plan(src / "zz" / "leaky.txt", walls=[(0, 0, 400, 0), (0, 0, 0, 300)])
    args = ["generate", "--source", "r2v", "--r2v-dir", str(src), "--out", str(tmp_path / "o"),
            "--workers", "2", "--seed", "0", "--layouts-per-shard", "4", "--max-steps", "12",
            "--frame-every", "4", "--num-frames", "3", "--no-progress"]
    assert main(args) == 2
    assert "leaky.txt" in capsys.readouterr().err and not (tmp_path / "o" / "manifest.json").exists()
    assert main(args + ["--skip-bad"]) == 0
    assert "leaky.txt: walls leak" in capsys.readouterr().err
    man = fmt.load_manifest(tmp_path / "o")
    assert sum(s.layouts for s in man.shards) == len(good)
    assert man.config["source"] == "r2v" and any(p.endswith("leaky.txt") for p in man.config["skipped_files"])
    assert any("walls leak" in r for r in man.config["skip_reasons"])
    ids = set()
    for s in man.shards:
        ids |= set(fmt.read_shard(tmp_path / "o" / s.file).layout_ids.tolist())
    assert ids == {p.relative_to(R2V_ROOT).with_suffix("").as_posix() for p in good}
    json.dumps(man.config)


@needs_r2v
def test_floorplan_stats_r2v(tmp_path, capsys):
    src = tmp_path / "r2v"
    for p in _sample(4):
        dst = src / p.relative_to(R2V_ROOT)
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(p, dst)
    assert main(["floorplan-stats", "--source", "r2v", "--r2v-dir", str(src),
                 "--json", str(tmp_path / "s.json")]) == 0
    stats = json.loads((tmp_path / "s.json").read_text())
    assert stats["sources"].get("r2v", 0) >= 1 and stats["front_doors_per_plan"]["mean"] == 1.0


def test_explore_cli_on_synthetic_file(tmp_path):
    plan = write_plan(tmp_path / "data" / "a" / "plan.txt")
    out = tmp_path / "episode.png"
    assert main(["explore", "--source", "r2v", "--path", str(plan), "--r2v-dir", str(tmp_path / "data"),
                 "--out", str(out), "--frames", "2", "--max-steps", "20", "--frame-every", "10",
                 "--num-frames", "2"]) == 0
    assert out.is_file() and out.stat().st_size > 0
