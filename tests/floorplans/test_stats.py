"""Floorplan statistics on hand-made plans with known answers."""

from __future__ import annotations

import numpy as np

from semsight_bench import semantics as sem
from semsight_bench.floorplans import Floorplan
from semsight_bench.floorplans.procedural import generate_floorplan
from semsight_bench.floorplans.stats import floorplan_stats, footprint_shape, format_stats_table, room_counts


def _plan(l_shape: bool, with_ids: bool = True) -> Floorplan:
    lab = np.full((64, 64), sem.OUTSIDE, np.uint8)
    inst = np.zeros((64, 64), np.int32)
    lab[10:50, 10:50] = sem.WALL
    lab[12:30, 12:48] = sem.LIVING_ROOM
    inst[12:30, 12:48] = 1
    lab[32:48, 12:28] = sem.BEDROOM
    inst[32:48, 12:28] = 2
    lab[32:48, 30:48] = sem.BEDROOM
    inst[32:48, 30:48] = 3
    lab[30:32, 16:20] = sem.DOORWAY
    lab[30:32, 36:40] = sem.DOORWAY
    lab[10:12, 20:26] = sem.ENTRANCE_DOOR
    if l_shape:
        lab[40:50, 40:50] = sem.OUTSIDE
        inst[40:50, 40:50] = 0
    return Floorplan(lab, inst if with_ids else np.zeros_like(inst), "test", f"l{int(l_shape)}")


def test_counts_areas_doors_and_shapes():
    rect, ell = _plan(False), _plan(True)
    assert room_counts(rect).tolist() == [2, 1, 0, 0, 0, 0]
    assert room_counts(_plan(False, with_ids=False)).tolist() == [2, 1, 0, 0, 0, 0]  # components fallback
    assert footprint_shape(rect.labels) == (4, 0.0)
    corners, deficit = footprint_shape(ell.labels)
    assert corners == 6 and 0.03 < deficit < 0.1
    s = floorplan_stats([rect, ell, rect])
    assert s["plans"] == 3 and s["distinct_plans"] == 2
    assert s["rooms_per_plan"]["bedroom"] == {"mean": 2.0, "min": 2.0, "max": 2.0}
    assert s["interior_doors_per_plan"]["mean"] == 2.0 and s["front_doors_per_plan"]["max"] == 1.0
    assert abs(s["footprint_fraction"]["max"] - 1600 / 4096) < 1e-9
    assert abs(s["non_rectangular_share"] - 1 / 3) < 1e-9
    # mean of plans
    assert abs(s["area_fraction_of_footprint"]["living_room"] - (2 * 648 / 1600 + 648 / 1500) / 3) < 1e-9
    assert s["footprint_corners_histogram"] == {"4": 2, "6": 1}
    table = format_stats_table(s)
    assert "plans: 3 (2 distinct)" in table and "non-rectangular share" in table


def test_procedural_counts_match_generator_rooms():
    plans = [generate_floorplan(seed) for seed in range(10)]
    s = floorplan_stats(plans)
    beds = [len([r for r in p.rooms if r.cls == sem.BEDROOM]) for p in plans]
    assert s["rooms_per_plan"]["bedroom"]["mean"] == np.mean(beds)
    assert s["front_doors_per_plan"] == {"mean": 1.0, "min": 1.0, "max": 1.0}
    assert 0.25 <= s["footprint_fraction"]["min"] and s["footprint_fraction"]["max"] <= 0.45


def test_door_graph_depth_and_shapes():
    from semsight_bench.floorplans.stats import (
        door_graph,
        format_comparison,
        graph_depths,
        room_shapes,
        structure_stats,
    )

    fp = _plan(False)
    adj, front = door_graph(fp)
    assert adj == {1: {2, 3}, 2: {1}, 3: {1}} and front == {1}
    assert graph_depths(adj, front) == {1: 1, 2: 2, 3: 2}
    shapes = room_shapes(fp)
    assert shapes[1][0] == sem.LIVING_ROOM and shapes[1][1] == 18 * 36 and shapes[1][2] == 2.0
    assert 17 <= shapes[1][3] <= 19 and shapes[1][4] == 1.0  # an 18 px wide room: corridor-like
    st = structure_stats(fp)
    assert (st["living_degree"] == 2 and st["depth_max"] == 2 and st["corridors"] == 1
            and st["leaf_share"] == 2 / 3)
    s = floorplan_stats([fp, _plan(True)])
    assert s["plans_with_corridor"] == 1.0 and s["depth_histogram"] == {"2": 2}
    table = format_comparison({"a": s, "b": s})
    assert "| door-graph depth from the front door |" in table and table.count("\n") > 20


def test_footprint_aspect_front_distances_and_one_bedroom():
    from semsight_bench.floorplans.stats import footprint_aspect, front_distances, structure_stats

    fp = _plan(False)
    assert footprint_aspect(fp.labels) == 1.0
    wide = fp.labels.copy()
    wide[10:50, 50:60] = sem.WALL  # 40 x 50 bounding box
    assert footprint_aspect(wide) == 50 / 40
    d = front_distances(fp)
    # front door centre (10.5, 22.5); bedrooms centred at (39.5, 19.5) and (39.5, 38.5); diagonal of 40 x 40
    expect = (np.hypot(29, 3) + np.hypot(29, 16)) / 2 / np.hypot(40, 40)
    assert set(d) == {sem.BEDROOM} and abs(d[sem.BEDROOM] - expect) < 1e-9
    st = structure_stats(fp)
    assert st["one_bedroom_share"] == 0.0 and abs(st["bedroom_front_distance"] - expect) < 1e-9
    assert "kitchen_front_distance" not in st  # only classes the plan has
    one = _plan(False)
    one.labels[32:48, 30:48] = sem.KITCHEN
    st1 = structure_stats(one)
    assert st1["one_bedroom_share"] == 1.0 and "kitchen_front_distance" in st1
    s = floorplan_stats([fp, one])
    assert (s["structure"]["one_bedroom_share"]["mean"] == 0.5
            and s["structure"]["kitchen_front_distance"]["max"] > 0)
    table = format_stats_table(s)
    assert "kitchen distance from front door" in table and "balcony distance" not in table


def test_footprint_offset_zero_when_centred():
    from semsight_bench.floorplans.stats import footprint_offset, structure_stats

    fp = _plan(False)  # box rows/cols 10-49 on a 64 px canvas: centre (30, 30), canvas centre (32, 32)
    assert abs(footprint_offset(fp.labels) - np.hypot(2, 2) / 64) < 1e-12
    centred = np.roll(fp.labels, (2, 2), axis=(0, 1))
    assert footprint_offset(centred) == 0.0
    assert footprint_offset(np.full((8, 8), sem.OUTSIDE, np.uint8)) == 0.0
    assert structure_stats(fp)["footprint_offset"] == footprint_offset(fp.labels)
