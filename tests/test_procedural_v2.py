"""The v2 procedural generator, v3 (v2 with real proportions), v4 (v3 with the structure of Japanese
apartments) and v5 (the default, v4 centred on the canvas): validity over 1,000 seeds, structure,
determinism, v1-v4 unchanged."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from test_procedural import _count, _footprint_kind, plan_problems

from semsight_bench import semantics as sem
from semsight_bench.errors import UserError
from semsight_bench.floorplans.procedural import ProceduralConfig, generate_floorplan
from semsight_bench.floorplans.stats import door_graph, floorplan_stats, graph_depths, room_shapes

#: sha256 over labels+instances of v1 seeds 0-199 (defaults) and 0-49 (3 bedrooms, 2 bathrooms), computed from
#: the v1 code before v2 existed: selecting generator="v1" must keep giving byte-identical plans.
V1_DEFAULT_200 = "b2f375ddb2bafa621ddf118537e896ae498681b08b467d53b01b2713349f1161"
V1_CFG_50 = "bf20e32b0d951107125ebc1cc7719e7847b090ad155114b57cb8c7c6c44fe7e1"
#: the same over v2 seeds 0-199 (defaults), computed before v3 shared v2's layout code.
V2_DEFAULT_200 = "4e69846affdbd051f8a88c7eb1080cb706d59c1e644fd7b07a1440bdce11acf0"
#: the same over v3 seeds 0-99, computed before v4 shared the layout code.
V3_DEFAULT_100 = "be4b9ca884452ee189d8114714d00283da775b20699c5ff365e0af33e8dcdecb"
#: v4 seeds 0-99: the plans of the documented runs (docs/results*.md; v5 plans are these translated, tested below).
V4_DEFAULT_100 = "4c0c1fa0c1f9377280afad1c3ae9aff6493d6114dc2a66326d09649da4794606"


def v2_problems(fp) -> list[str]:
    """v1's checker, except that a corridor (a living_room instance at most 30 px wide) may be under 1,500 px."""
    shapes = room_shapes(fp)
    corridors_ok = all(a >= 600 and w <= 30 for c, a, _, w, _ in shapes.values() if c == sem.LIVING_ROOM and a < 1500)
    return [p for p in plan_problems(fp) if not (corridors_ok and p.startswith("living_room of "))]


def _digest(seeds: range, cfg: ProceduralConfig) -> str:
    h = hashlib.sha256()
    for s in seeds:
        fp = generate_floorplan(s, cfg)
        h.update(fp.labels.tobytes())
        h.update(fp.instances.tobytes())
    return h.hexdigest()


def test_v1_still_selectable_and_byte_identical():
    assert _digest(range(200), ProceduralConfig(generator="v1")) == V1_DEFAULT_200
    assert _digest(range(50), ProceduralConfig(bedrooms=(3, 3), bathrooms=(2, 2), generator="v1")) == V1_CFG_50


V2 = ProceduralConfig(generator="v2")


V3 = ProceduralConfig(generator="v3")


def test_default_is_v5():
    assert ProceduralConfig().generator == "v5"
    fp = generate_floorplan(3)
    assert fp.meta["generator"] == "v5" and fp.id == "procedural-000003" and fp.source == "procedural"
    for older in ("v1", "v2", "v3", "v4"):
        assert generate_floorplan(3, ProceduralConfig(generator=older)).labels.tobytes() != fp.labels.tobytes()


def test_1000_v2_plans_valid_and_diverse():
    """Seeds 0-999: every bar of v1's checker, all distinct, rectangular and other footprints, counts vary."""
    bad, digests, corners, baths, stor, beds = {}, set(), [], [], [], []
    fracs = []
    for seed in range(1000):
        fp = generate_floorplan(seed, V2)
        problems = v2_problems(fp)
        if problems:
            bad[seed] = problems
        digests.add(fp.labels.tobytes())
        corners.append(_footprint_kind(fp.labels))
        baths.append(_count(fp, sem.BATHROOM))
        stor.append(_count(fp, sem.STORAGE))
        beds.append(_count(fp, sem.BEDROOM))
        fracs.append((fp.labels != sem.OUTSIDE).mean())
    assert not bad, f"invalid plans: {dict(list(bad.items())[:5])}"
    assert len(digests) == 1000
    rect = np.mean([c == 4 for c in corners])
    assert 0.1 < rect < 0.5, rect  # real (R2V) plans: about 25% rectangular footprints
    assert len(set(corners)) >= 4
    assert set(beds) == {1, 2, 3} and set(baths) == {2, 3} and np.mean(stor) > 1.2
    assert 0.22 <= min(fracs) and max(fracs) <= 0.48


def test_v2_structure_corridor_and_depth():
    """A corridor (a thin living_room instance) takes the front door; door-graph depth goes beyond 2."""
    stats = floorplan_stats(generate_floorplan(s, V2) for s in range(60))
    st = stats["structure"]
    assert stats["plans_with_corridor"] > 0.9
    assert st["depth_max"]["mean"] > 2.8 and st["living_degree"]["mean"] < 4.0
    assert stats["area_fraction_of_footprint"]["living_room"] < 0.38
    assert st["non_rect_room_share"]["mean"] > 0.05
    for seed in range(10):
        fp = generate_floorplan(seed, V2)
        adj, front = door_graph(fp)
        shapes = room_shapes(fp)
        assert len(front) == 1 and shapes[next(iter(front))][0] == sem.LIVING_ROOM
        assert shapes[next(iter(front))][3] <= 30  # the front door opens onto the corridor
        assert set(graph_depths(adj, front)) == set(shapes)  # every room has a door path


def test_v2_determinism_and_conventions():
    a, b = generate_floorplan(77, V2), generate_floorplan(77, V2)
    assert a.labels.tobytes() == b.labels.tobytes() and a.instances.tobytes() == b.instances.tobytes()
    assert a.labels.flags["C_CONTIGUOUS"] and a.instances.flags["C_CONTIGUOUS"]
    for seed in range(20):
        for d in generate_floorplan(seed, V2).doors:
            h, w = d.bbox[2] - d.bbox[0], d.bbox[3] - d.bbox[1]
            if d.cls == sem.DOORWAY:
                assert min(h, w) == 2 and 12 <= max(h, w) <= 16, (seed, d)
            else:
                assert min(h, w) == 3 and 14 <= max(h, w) <= 18, (seed, d)
    orient = {tuple(np.argwhere(generate_floorplan(s, V2).labels == sem.ENTRANCE_DOOR).mean(0) > 128) for s in range(40)}
    assert len(orient) >= 3  # rotations/flips put the front door on different sides


def test_v2_config_and_canvas():
    cfg = ProceduralConfig(v2_bedrooms=(3, 3), v2_wet_rooms=(1, 1), v2_balconies=(2, 2), p_rect_footprint=0.0,
                           generator="v2")
    for seed in range(10):
        fp = generate_floorplan(seed, cfg)
        assert _count(fp, sem.BEDROOM) == 3 and _count(fp, sem.BATHROOM) == 1 and not v2_problems(fp)
    assert generate_floorplan(1, ProceduralConfig(height=192, width=192)).labels.shape == (192, 192)
    assert generate_floorplan(2, ProceduralConfig(height=256, width=320)).labels.shape == (256, 320)
    with pytest.raises(UserError, match="ProceduralConfig.generator"):
        ProceduralConfig(generator="v9").validate()
    with pytest.raises(UserError, match="ProceduralConfig.v2_bedrooms"):
        generate_floorplan(0, ProceduralConfig(v2_bedrooms=(0, 2)))
    with pytest.raises(UserError, match="ProceduralConfig.p_rect_footprint"):
        ProceduralConfig(p_rect_footprint=1.5).validate()
    assert ProceduralConfig.from_dict(cfg.to_dict()) == cfg


def test_v2_byte_identical_since_v3_shares_its_code():
    assert _digest(range(200), ProceduralConfig(generator="v2")) == V2_DEFAULT_200


def test_v3_plans_valid_with_real_proportions():
    """v3 (v2's layout with R2V-like room sizes): valid, deterministic, its own plans, and its room shares
    move towards the real plans' (bedrooms 32% / living_room 18% of the footprint) from v2's (20% / 34%)."""
    v3 = V3
    plans = [generate_floorplan(s, v3) for s in range(120)]
    problems = {i: v2_problems(fp) for i, fp in enumerate(plans)}
    bad = {i: p for i, p in problems.items() if p}
    assert not bad, f"invalid v3 plans: {dict(list(bad.items())[:5])}"
    assert all(fp.meta["generator"] == "v3" for fp in plans)
    assert plans[7].labels.tobytes() == generate_floorplan(7, v3).labels.tobytes()
    assert plans[7].labels.tobytes() != generate_floorplan(7, V2).labels.tobytes()
    share3 = floorplan_stats(plans)["area_fraction_of_footprint"]
    share2 = floorplan_stats(generate_floorplan(s, V2) for s in range(120))["area_fraction_of_footprint"]
    assert share3["bedroom"] > share2["bedroom"] + 0.05 and share3["bedroom"] > 0.25
    assert share3["living_room"] < share2["living_room"] - 0.05
    assert share3["kitchen"] >= share2["kitchen"] - 0.01


def test_1000_v3_plans_valid_and_diverse():
    """Seeds 0-999 of v3: no seed exhausts max_attempts (crowded draws drop a closet or bedroom),
    every plan passes the checker, footprints and counts vary."""
    beds, corners, bad = [], [], {}
    for seed in range(1000):
        fp = generate_floorplan(seed, V3)
        problems = v2_problems(fp)
        if problems:
            bad[seed] = problems
        beds.append(_count(fp, sem.BEDROOM))
        corners.append(_footprint_kind(fp.labels))
    assert not bad, f"invalid plans: {dict(list(bad.items())[:5])}"
    assert set(beds) == {1, 2, 3} and 1.5 < np.mean(beds) < 2.0
    assert 0.1 < np.mean([c == 4 for c in corners]) < 0.5


def test_v3_byte_identical_since_v4_shares_its_code():
    assert _digest(range(100), ProceduralConfig(generator="v3")) == V3_DEFAULT_100


def test_v4_plans_are_those_of_the_documented_runs():
    assert _digest(range(100), ProceduralConfig(generator="v4")) == V4_DEFAULT_100


def test_v5_plans_are_v4_plans_centred():
    """Each v5 plan is its v4 plan translated so that the footprint's bounding box is centred (within half a
    pixel), on every canvas shape; nothing else changes."""
    from semsight_bench.floorplans.stats import footprint_offset

    for shape in ((256, 256), (256, 320)):
        h, w = shape
        for seed in range(40):
            a = generate_floorplan(seed, ProceduralConfig(generator="v4", height=h, width=w))
            b = generate_floorplan(seed, ProceduralConfig(generator="v5", height=h, width=w))
            assert b.meta["generator"] == "v5" and b.labels.shape == shape
            ya, xa = np.nonzero(a.labels != sem.OUTSIDE)
            yb, xb = np.nonzero(b.labels != sem.OUTSIDE)
            dy, dx = yb.min() - ya.min(), xb.min() - xa.min()
            assert np.array_equal(np.roll(a.labels, (dy, dx), axis=(0, 1)), b.labels), seed
            assert np.array_equal(np.roll(a.instances, (dy, dx), axis=(0, 1)), b.instances), seed
            assert abs(yb.min() + yb.max() + 1 - h) <= 1 and abs(xb.min() + xb.max() + 1 - w) <= 1
            assert footprint_offset(b.labels) <= 1 / min(shape)
    offsets = [footprint_offset(generate_floorplan(s, ProceduralConfig(generator="v4")).labels) for s in range(40)]
    assert np.mean(offsets) > 0.05  # v4 places plans at random


def _aspect_and_kitchen_distance(fp) -> tuple[float, float]:
    """Footprint bounding-box aspect (long / short) and the kitchen's distance from the front door / bbox diagonal."""
    ys, xs = np.nonzero(fp.labels != sem.OUTSIDE)
    h, w = np.ptp(ys) + 1, np.ptp(xs) + 1
    door = np.argwhere(fp.labels == sem.ENTRANCE_DOOR).mean(axis=0)
    kit = np.argwhere(fp.labels == sem.KITCHEN).mean(axis=0)
    return max(h, w) / min(h, w), float(np.hypot(*(kit - door)) / np.hypot(h, w))


def test_v4_plans_valid_with_japanese_structure():
    """v4: every seed of 0-999 valid; compared with v3 (120 seeds each) it has longer footprints, the kitchen
    nearer the front door, more one-bedroom plans, and one-room (1K) plans whose only living_room is the corridor."""
    v4 = ProceduralConfig(generator="v4")
    bad, plans = {}, []
    for seed in range(1000):
        fp = generate_floorplan(seed, v4)
        if problems := v2_problems(fp):
            bad[seed] = problems
        if seed < 120:
            plans.append(fp)
    assert not bad, f"invalid v4 plans: {dict(list(bad.items())[:5])}"
    assert all(fp.meta["generator"] == "v4" for fp in plans)
    assert plans[5].labels.tobytes() == generate_floorplan(5, v4).labels.tobytes()
    v3_plans = [generate_floorplan(s, V3) for s in range(120)]
    assert plans[5].labels.tobytes() != v3_plans[5].labels.tobytes()
    a4, k4 = np.array([_aspect_and_kitchen_distance(fp) for fp in plans]).T
    a3, k3 = np.array([_aspect_and_kitchen_distance(fp) for fp in v3_plans]).T
    assert a4.mean() > a3.mean() + 0.1 and np.mean(a4 > 1.6) > 2 * np.mean(a3 > 1.6)
    assert k4.mean() < k3.mean() - 0.1
    one_bed = [_count(fp, sem.BEDROOM) == 1 for fp in plans]
    assert np.mean(one_bed) > np.mean([_count(fp, sem.BEDROOM) == 1 for fp in v3_plans]) + 0.03
    studios = [fp for fp in plans if _count(fp, sem.LIVING_ROOM) == 1]
    assert len(studios) >= 10
    for fp in studios:  # the one living_room is the corridor that takes the front door
        adj, front = door_graph(fp)
        shapes = room_shapes(fp)
        assert shapes[next(iter(front))][0] == sem.LIVING_ROOM and shapes[next(iter(front))][3] <= 30
