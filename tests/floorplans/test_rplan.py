"""RPLAN PNG loader: round trip of real-format files and one clear error per bad input."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from semsight_bench import semantics as sem
from semsight_bench.errors import UserError
from semsight_bench.floorplans.procedural import generate_floorplan
from semsight_bench.floorplans.rplan import (
    floorplan_to_rplan,
    iter_rplan,
    list_rplan_files,
    load_rplan,
    write_rplan_png,
)
from semsight_bench.floorplans.types import Floorplan


def handmade_rplan() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A 256x256 plan using every one of the 18 RPLAN codes, built without the project's writer."""
    cat = np.full((256, 256), 13, np.uint8)  # external area
    inst = np.zeros((256, 256), np.uint8)
    cat[40:200, 40:220] = 14  # exterior wall ring (3 px)
    cat[43:197, 43:217] = 16  # interior walls between rooms
    rooms = [(0, 45, 45, 120, 120), (1, 45, 122, 120, 170), (5, 45, 172, 120, 215), (2, 122, 45, 160, 90),
             (3, 122, 92, 160, 120), (4, 122, 122, 160, 170), (6, 122, 172, 160, 215), (7, 162, 45, 195, 90),
             (8, 162, 92, 195, 120), (9, 162, 122, 195, 150), (10, 162, 152, 195, 180),
             (11, 162, 182, 180, 215),
             (12, 182, 182, 195, 215)]
    for k, (code, r0, c0, r1, c1) in enumerate(rooms, start=1):
        cat[r0:r1, c0:c1] = code
        inst[r0:r1, c0:c1] = k
    cat[80:95, 120:122] = 17  # an interior door
    cat[40:43, 60:75] = 15  # the front door in the exterior wall
    boundary = np.where(cat == 14, 127, 0).astype(np.uint8)
    boundary[cat == 15] = 255
    inside = np.where(cat == 13, 0, 255).astype(np.uint8)
    return boundary, cat, inst, inside


def write_raw_png(path: Path, boundary, category, instance, inside) -> Path:
    """Write PNG channels in PNG order with OpenCV's BGRA convention (B=instance, G=category, R=boundary)."""
    assert cv2.imwrite(str(path), np.stack([instance, category, boundary, inside], axis=-1))
    return path


def test_real_format_png_round_trips_with_design_mapping(tmp_path):
    b, c, i, m = handmade_rplan()
    path = write_raw_png(tmp_path / "12345.png", b, c, i, m)
    fp = load_rplan(path)
    assert fp.source == "rplan" and fp.id == "12345" and fp.labels.shape == (256, 256)
    np.testing.assert_array_equal(fp.labels, sem.RPLAN_TO_CHANNEL[c])
    assert fp.labels[41, 65] == sem.ENTRANCE_DOOR and fp.labels[100, 60] == sem.LIVING_ROOM
    assert fp.labels[100, 140] == sem.BEDROOM and fp.labels[140, 60] == sem.KITCHEN
    assert fp.labels[185, 200] == sem.STORAGE and fp.labels[0, 0] == sem.OUTSIDE
    rooms = np.isin(fp.labels, sem.ROOM_CLASSES)
    np.testing.assert_array_equal(fp.instances[rooms], i[rooms])
    assert (fp.instances[~rooms] == 0).all()
    # the project's writer produces the same bytes-level channels
    path2 = write_rplan_png(tmp_path / "w.png", c, i)
    raw = cv2.imread(str(path2), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(raw[..., 2], b)
    np.testing.assert_array_equal(raw[..., 1], c)
    np.testing.assert_array_equal(raw[..., 0], i)
    np.testing.assert_array_equal(raw[..., 3], m)


def test_procedural_plan_round_trips(tmp_path):
    fp = generate_floorplan(11)
    codes, inst = floorplan_to_rplan(fp)
    assert set(np.unique(codes).tolist()) >= {0, 1, 2, 3, 13, 14, 15, 16, 17}
    back = load_rplan(write_rplan_png(tmp_path / "p.png", codes, inst))
    np.testing.assert_array_equal(back.labels, fp.labels)
    np.testing.assert_array_equal(back.instances, fp.instances)


def test_plan_is_kept_where_it_lies_and_converts_the_same_trimmed(tmp_path):
    """No refitting or re-centring: an off-centre plan loads in place, and a plan cut to its footprint
    (walls on the array border, no outside left) keeps its exterior wall when written back."""
    b, c, i, m = handmade_rplan()
    moved = [np.roll(a, (-40, 36), axis=(0, 1)) for a in (b, c, i, m)]  # footprint at rows 0-159, cols 76-255
    fp = load_rplan(write_raw_png(tmp_path / "corner.png", *moved))
    np.testing.assert_array_equal(fp.labels, sem.RPLAN_TO_CHANNEL[moved[1]])
    foot = np.nonzero(fp.labels != sem.OUTSIDE)
    assert (foot[0].min(), foot[0].max(), foot[1].min(), foot[1].max()) == (0, 159, 76, 255)
    full = load_rplan(write_raw_png(tmp_path / "full.png", b, c, i, m))
    box = np.s_[40:200, 40:220]  # the footprint's bounding box
    trimmed = Floorplan(full.labels[box].copy(), full.instances[box].copy(), "rplan", "t")
    assert not (trimmed.labels == sem.OUTSIDE).any()
    codes, inst = floorplan_to_rplan(trimmed)
    np.testing.assert_array_equal(codes, floorplan_to_rplan(full)[0][box])
    assert codes[0, 0] == codes[-1, -1] == 14 and codes[81, 60] == 16  # border: exterior; inside: interior
    back = load_rplan(write_rplan_png(tmp_path / "t.png", codes, inst), size=None)
    np.testing.assert_array_equal(back.labels, trimmed.labels)
    np.testing.assert_array_equal(back.instances, trimmed.instances)


def test_directory_and_split_file(tmp_path):
    b, c, i, m = handmade_rplan()
    for name in ("b", "a", "c"):
        write_raw_png(tmp_path / f"{name}.png", b, c, i, m)
    (tmp_path / "notes.txt").write_text("x")
    assert [p.name for p in list_rplan_files(tmp_path)] == ["a.png", "b.png", "c.png"]
    split = tmp_path / "test.txt"
    split.write_text("# test split\nc\nb.png\n\n")
    assert [fp.id for fp in iter_rplan(tmp_path, split)] == ["c", "b"]
    split.write_text("a\nzzz\n")
    with pytest.raises(UserError, match=r"test\.txt: 1 listed plan\(s\) missing .*zzz\.png"):
        list_rplan_files(tmp_path, split)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(UserError, match="empty: no .png files"):
        list_rplan_files(empty)
    with pytest.raises(UserError, match="not a directory"):
        list_rplan_files(tmp_path / "nope")


def _bad(tmp_path: Path, name: str, **changes) -> Path:
    b, c, i, m = handmade_rplan()
    arrays = {"boundary": b, "category": c, "instance": i, "inside": m}
    arrays.update(changes)
    return write_raw_png(tmp_path / name, arrays["boundary"], arrays["category"], arrays["instance"],
                         arrays["inside"])


def test_wrong_size(tmp_path):
    b, c, i, m = handmade_rplan()
    path = write_raw_png(tmp_path / "small.png", b[:128], c[:128], i[:128], m[:128])
    with pytest.raises(UserError, match=r"small\.png: expected size 256x256, got 128x256"):
        load_rplan(path)
    assert load_rplan(path, size=None).labels.shape == (128, 256)


def test_wrong_channel_count(tmp_path):
    b, c, i, m = handmade_rplan()
    path = tmp_path / "rgb.png"
    cv2.imwrite(str(path), np.stack([i, c, b], axis=-1))
    with pytest.raises(UserError, match=r"rgb\.png: expected 4 channels .*got 3"):
        load_rplan(path)
    cv2.imwrite(str(path), c)
    with pytest.raises(UserError, match=r"rgb\.png: expected 4 channels .*got 1"):
        load_rplan(path)


def test_codes_out_of_range(tmp_path):
    _, c, _, _ = handmade_rplan()
    c = c.copy()
    c[0, 0], c[0, 1] = 18, 200
    with pytest.raises(UserError, match=r"codes\.png: category codes outside 0-17: \[18, 200\]"):
        load_rplan(_bad(tmp_path, "codes.png", category=c))


def test_empty_interior(tmp_path):
    with pytest.raises(UserError, match=r"empty\.png: empty interior"):
        load_rplan(_bad(tmp_path, "empty.png", inside=np.zeros((256, 256), np.uint8)))


def test_not_png_and_truncated(tmp_path):
    fake = tmp_path / "fake.png"
    fake.write_bytes(b"GIF89a not a png at all")
    with pytest.raises(UserError, match=r"fake\.png: not a PNG file"):
        load_rplan(fake)
    good = _bad(tmp_path, "good.png")
    data = good.read_bytes()
    cut = tmp_path / "cut.png"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(UserError, match=r"cut\.png: truncated PNG"):
        load_rplan(cut)
    with pytest.raises(UserError, match=r"missing\.png: file not found"):
        load_rplan(tmp_path / "missing.png")


def test_errors_are_one_line(tmp_path):
    fake = tmp_path / "x.png"
    fake.write_bytes(b"nope")
    with pytest.raises(UserError) as info:
        load_rplan(fake)
    assert "\n" not in str(info.value) and str(fake) in str(info.value)
