"""The procedural generator and its presets: validity of 1,000 plans per preset, structure, the same plan on
every drawing board, determinism, digests, configuration."""

from __future__ import annotations

import dataclasses
import hashlib
import json

import cv2
import numpy as np
import pytest

from semsight_bench import semantics as sem
from semsight_bench.errors import UserError
from semsight_bench.floorplans import Floorplan
from semsight_bench.floorplans.procedural import (
    PRESETS,
    ProceduralConfig,
    Proportions,
    _Draws,
    generate_floorplan,
)
from semsight_bench.floorplans.stats import (
    door_graph,
    floorplan_stats,
    footprint_offset,
    graph_depths,
    room_shapes,
)

#: Independent plausibility minimum per room class (px at ~0.07 m/px: bedroom ~3 m2, bathroom ~1 m2).
PLAUSIBLE_MIN_AREA = {sem.BEDROOM: 600, sem.LIVING_ROOM: 1500, sem.KITCHEN: 300, sem.BATHROOM: 200,
                      sem.BALCONY: 100, sem.STORAGE: 80}
#: sha256 over labels + instances of seeds 0-99 on the default 256x256 board, per preset: a change to any
#: plan of a preset shows here (the documented runs used these plans).
DIGESTS = {"lifull": "854cb1d7d21ccf6a5361efb938b953808a8519208df6166f7561d6bb1b32d42c",
           "corridor": "ef4dbf23f8b34f20aebec381592d1aa1aa3ea34b8ad83823254549e804c1a77a"}
LIFULL = ProceduralConfig()
CORRIDOR = ProceduralConfig(preset="corridor")
K4 = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], np.uint8)


def plan_problems(fp: Floorplan, shape: tuple[int, int] = (256, 256)) -> list[str]:
    """Every validity rule (docs/floorplans.md, "Tests") a plan violates (empty when valid), from the arrays.

    A corridor (a living_room instance at most 30 px wide, at least 600 px) may be under the living room's
    plausibility minimum.
    """
    lab, inst = fp.labels, fp.instances
    problems = []
    if lab.dtype != np.uint8 or lab.shape != shape or int(lab.max()) > 9:
        problems.append("codes/shape")
    door = (lab == sem.ENTRANCE_DOOR).astype(np.uint8)
    n_door, _ = cv2.connectedComponents(door, connectivity=8)
    if n_door != 2:
        problems.append(f"{n_door - 1} front door components")
        return problems
    ring = cv2.dilate(door, K4).astype(bool) & ~door.astype(bool)
    if not (lab[ring] == sem.OUTSIDE).any():
        problems.append("front door not next to outside")
    if not (lab[ring] == sem.WALL).any():
        problems.append("front door not in a wall")
    trav = sem.traversable_mask(lab).astype(np.uint8)
    _, cc = cv2.connectedComponents(trav, connectivity=4)
    start = cc[door.astype(bool)][0]
    rooms = np.isin(lab, sem.ROOM_CLASSES)
    if (cc[rooms] != start).any():
        problems.append("room cells unreachable from the front door")
    if (cc[trav.astype(bool)] != start).any():
        problems.append("traversable cells unreachable from the front door")
    present = set(np.unique(lab).tolist())
    for cls in (sem.BEDROOM, sem.LIVING_ROOM, sem.KITCHEN, sem.BATHROOM):
        if cls not in present:
            problems.append(f"no {sem.CLASS_NAMES[cls]}")
    key = inst[rooms].astype(np.int64) * 16 + lab[rooms]  # (instance, class) pairs of all room cells
    counts = np.bincount(key)
    pairs = np.nonzero(counts)[0]
    ids, classes = pairs // 16, pairs % 16
    if np.unique(ids).size != ids.size:
        problems.append("an instance mixes room classes")
    shapes = room_shapes(fp).items()
    corridors = {i for i, (c, a, _, w, _) in shapes if c == sem.LIVING_ROOM and a >= 600 and w <= 30}
    for i, cls, area in zip(ids.tolist(), classes.tolist(), counts[pairs].tolist(), strict=True):
        if area < PLAUSIBLE_MIN_AREA[cls] and i not in corridors:
            problems.append(f"{sem.CLASS_NAMES[cls]} of {area} px")
    if (inst[rooms] == 0).any() or (inst[~rooms] != 0).any():
        problems.append("instances do not match room cells")
    return problems


def _footprint_kind(labels: np.ndarray) -> int:
    """Number of polygon corners of the footprint (4 = rectangle, 6 = L, 8+ = T/U/stepped)."""
    foot = (labels != sem.OUTSIDE).astype(np.uint8)
    contours, _ = cv2.findContours(foot, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return len(cv2.approxPolyDP(max(contours, key=cv2.contourArea), 1.5, True))


def _count(fp: Floorplan, cls: int) -> int:
    """Rooms of a class = distinct instance ids on its cells."""
    ids = np.unique(fp.instances[fp.labels == cls])
    return int((ids > 0).sum())


def _trimmed(fp: Floorplan) -> tuple[np.ndarray, np.ndarray]:
    """Labels and instances cut to the footprint's bounding box."""
    ys, xs = np.nonzero(fp.labels != sem.OUTSIDE)
    box = (slice(ys.min(), ys.max() + 1), slice(xs.min(), xs.max() + 1))
    return fp.labels[box], fp.instances[box]


def _aspect_and_kitchen_distance(fp: Floorplan) -> tuple[float, float]:
    """Footprint bounding-box aspect (long / short), kitchen distance from the front door / bbox diagonal."""
    ys, xs = np.nonzero(fp.labels != sem.OUTSIDE)
    h, w = np.ptp(ys) + 1, np.ptp(xs) + 1
    door = np.argwhere(fp.labels == sem.ENTRANCE_DOOR).mean(axis=0)
    kit = np.argwhere(fp.labels == sem.KITCHEN).mean(axis=0)
    return max(h, w) / min(h, w), float(np.hypot(*(kit - door)) / np.hypot(h, w))


@pytest.mark.parametrize("preset", sorted(DIGESTS))
def test_preset_digest(preset):
    h = hashlib.sha256()
    for seed in range(100):
        fp = generate_floorplan(seed, ProceduralConfig(preset=preset))
        h.update(fp.labels.tobytes())
        h.update(fp.instances.tobytes())
    assert h.hexdigest() == DIGESTS[preset]


def test_default_is_lifull():
    assert ProceduralConfig().preset == "lifull" and list(PRESETS) == ["lifull", "corridor"]
    assert set(DIGESTS) == set(PRESETS)
    fp = generate_floorplan(3)
    assert fp.meta["preset"] == "lifull" and "generator" not in fp.meta
    assert fp.id == "procedural-000003" and fp.source == "procedural"
    other = generate_floorplan(3, CORRIDOR)
    assert other.meta["preset"] == "corridor" and other.labels.tobytes() != fp.labels.tobytes()


@pytest.mark.parametrize("preset,plans", [("lifull", 300), ("corridor", 300),
                                          pytest.param("lifull", 1000, marks=pytest.mark.slow),
                                          pytest.param("corridor", 1000, marks=pytest.mark.slow)])
def test_plans_valid_and_diverse(preset, plans):
    """Seeds 0..plans-1 of each preset (1,000 in the slow run): no seed exhausts max_attempts, every plan
    passes the checker, none identical, footprints and counts vary (measured on lifull / corridor: 32% / 23%
    rectangular footprints, 1.69 / 1.94 bedrooms, 1.18 / 1.54 closets per plan)."""
    cfg = ProceduralConfig(preset=preset)
    bad, digests, corners, beds, baths, stor, fracs = {}, set(), [], [], [], [], []
    for seed in range(plans):
        fp = generate_floorplan(seed, cfg)
        if problems := plan_problems(fp):
            bad[seed] = problems
        digests.add(fp.labels.tobytes())
        corners.append(_footprint_kind(fp.labels))
        beds.append(_count(fp, sem.BEDROOM))
        baths.append(_count(fp, sem.BATHROOM))
        stor.append(_count(fp, sem.STORAGE))
        fracs.append((fp.labels != sem.OUTSIDE).mean())
    assert not bad, f"invalid plans: {dict(list(bad.items())[:5])}"
    assert len(digests) == plans
    assert 0.15 < np.mean([c == 4 for c in corners]) < 0.4  # real (R2V) plans: about 25% rectangular
    assert len(set(corners)) >= 4
    assert set(beds) == {1, 2, 3} and set(baths) == {2, 3} and np.mean(stor) > 1.0
    assert 0.22 <= min(fracs) and max(fracs) <= 0.48
    assert 1.5 < np.mean(beds) < 2.1


def test_structure_corridor_and_depth():
    """A corridor (a thin living_room instance) takes the front door; door-graph depth goes beyond 2
    (seeds 0-59 of lifull: depth 3.15, living-room degree 2.8, living_room 24% of the footprint)."""
    stats = floorplan_stats(generate_floorplan(s) for s in range(60))
    st = stats["structure"]
    assert stats["plans_with_corridor"] > 0.9
    assert st["depth_max"]["mean"] > 2.8 and st["living_degree"]["mean"] < 3.5
    assert stats["area_fraction_of_footprint"]["living_room"] < 0.3
    assert st["non_rect_room_share"]["mean"] > 0.02
    for seed in range(10):
        fp = generate_floorplan(seed)
        adj, front = door_graph(fp)
        shapes = room_shapes(fp)
        assert len(front) == 1 and shapes[next(iter(front))][0] == sem.LIVING_ROOM
        assert shapes[next(iter(front))][3] <= 30  # the front door opens onto the corridor
        assert set(graph_depths(adj, front)) == set(shapes)  # every room has a door path


def test_presets_differ_as_documented():
    """lifull against corridor (seeds 0-119 each): longer footprints, the kitchen nearer the front door, more
    one-bedroom plans, and one-room (1K) plans whose only living_room is the corridor; corridor keeps the
    larger bedroom share."""
    lifull = [generate_floorplan(s) for s in range(120)]
    corridor = [generate_floorplan(s, CORRIDOR) for s in range(120)]
    a4, k4 = np.array([_aspect_and_kitchen_distance(fp) for fp in lifull]).T
    a3, k3 = np.array([_aspect_and_kitchen_distance(fp) for fp in corridor]).T
    assert a4.mean() > a3.mean() + 0.1 and np.mean(a4 > 1.6) > 2 * np.mean(a3 > 1.6)
    assert k4.mean() < k3.mean() - 0.1
    one_bed = np.mean([_count(fp, sem.BEDROOM) == 1 for fp in lifull])
    assert one_bed > np.mean([_count(fp, sem.BEDROOM) == 1 for fp in corridor]) + 0.03
    assert all(_count(fp, sem.LIVING_ROOM) == 2 for fp in corridor)  # no studios: corridor + living room
    studios = [fp for fp in lifull if _count(fp, sem.LIVING_ROOM) == 1]
    assert len(studios) >= 10
    for fp in studios:  # the one living_room is the corridor that takes the front door
        _, front = door_graph(fp)
        shapes = room_shapes(fp)
        assert shapes[next(iter(front))][0] == sem.LIVING_ROOM and shapes[next(iter(front))][3] <= 30
    share = {name: np.mean([(p.labels == sem.BEDROOM).sum() / (p.labels != sem.OUTSIDE).sum() for p in plans])
             for name, plans in (("lifull", lifull), ("corridor", corridor))}
    assert share["corridor"] > 0.25 and share["corridor"] > share["lifull"] + 0.01, share


@pytest.mark.parametrize("preset", ["lifull", "corridor"])
def test_the_board_never_changes_the_plan(preset):
    """The same seed on boards of 256 to 512 px, square or not: the same plan once trimmed to the footprint's
    bounding box, and that box centred on the board (within half a pixel)."""
    boards = ((256, 256), (320, 320), (256, 320), (320, 256), (512, 384))
    for seed in range(30):
        ref = _trimmed(generate_floorplan(seed, ProceduralConfig(preset=preset)))
        for h, w in boards:
            fp = generate_floorplan(seed, ProceduralConfig(preset=preset, height=h, width=w))
            assert fp.labels.shape == (h, w) and not plan_problems(fp, (h, w)), (seed, h, w)
            labels, inst = _trimmed(fp)
            assert np.array_equal(labels, ref[0]) and np.array_equal(inst, ref[1]), (seed, h, w)
            ys, xs = np.nonzero(fp.labels != sem.OUTSIDE)
            assert abs(ys.min() + ys.max() + 1 - h) <= 1 and abs(xs.min() + xs.max() + 1 - w) <= 1
            assert footprint_offset(fp.labels) <= 1 / min(h, w)


def test_checker_catches_broken_plans():
    fp = generate_floorplan(7)
    lab = fp.labels.copy()
    lab[lab == sem.DOORWAY] = sem.WALL  # seal every interior door
    assert any("unreachable" in p for p in plan_problems(Floorplan(lab, fp.instances, "t", "t")))
    lab = fp.labels.copy()
    lab[lab == sem.ENTRANCE_DOOR] = sem.WALL
    assert plan_problems(Floorplan(lab, fp.instances, "t", "t")) == ["0 front door components"]


def test_determinism_and_id():
    a, b = generate_floorplan(123), generate_floorplan(123, ProceduralConfig())
    assert a.labels.tobytes() == b.labels.tobytes() and a.instances.tobytes() == b.instances.tobytes()
    assert a.meta == b.meta and a.id == "procedural-000123" and a.source == "procedural"
    assert generate_floorplan(124).labels.tobytes() != a.labels.tobytes()
    assert a.labels.flags["C_CONTIGUOUS"] and a.instances.flags["C_CONTIGUOUS"]


def test_geometry_conventions():
    """Exterior walls 3 px, doorways 2 px deep and 12-16 px long, front doors 3 px deep and 14-18 px long;
    rotations and flips put the front door on different sides."""
    for seed in range(20):
        fp = generate_floorplan(seed)
        lab = fp.labels
        r = int(np.nonzero((lab == sem.WALL).any(axis=1))[0][0]) + 10
        cols = np.nonzero(lab[r] != sem.OUTSIDE)[0]
        assert np.isin(lab[r, cols[0]:cols[0] + 3], (sem.WALL, sem.ENTRANCE_DOOR)).all()
        for d in fp.doors:
            h, w = d.bbox[2] - d.bbox[0], d.bbox[3] - d.bbox[1]
            if d.cls == sem.DOORWAY:
                assert min(h, w) == 2 and 12 <= max(h, w) <= 16, (seed, d)
            else:
                assert min(h, w) == 3 and 14 <= max(h, w) <= 18, (seed, d)
    doors = [np.argwhere(generate_floorplan(s).labels == sem.ENTRANCE_DOOR).mean(0) for s in range(40)]
    orient = {tuple(d > 128) for d in doors}
    assert len(orient) >= 3


def test_between_is_inclusive():
    """The integer draw includes both ends, draws nothing for a one-value range, refuses an empty one."""
    rng = _Draws(np.random.default_rng(0))
    assert {rng.between(3, 5) for _ in range(300)} == {3, 4, 5}
    twin = _Draws(np.random.default_rng(0))
    assert rng.between(4, 4) == 4 and twin.between(4, 4) == 4
    a, b = _Draws(np.random.default_rng(1)), _Draws(np.random.default_rng(1))
    assert a.between(7, 7) == 7 and a.random() == b.random()  # nothing drawn
    with pytest.raises(ValueError, match="empty range"):
        a.between(5, 4)
    with pytest.raises(ValueError, match="Proportions.bed_h"):
        dataclasses.replace(PRESETS["lifull"], bed_h=(80, 60))
    assert isinstance(PRESETS["corridor"], Proportions)


def test_config_is_configurable_and_validated():
    cfg = ProceduralConfig(bedrooms=(3, 3), wet_rooms=(1, 1), balconies=(2, 2), p_rect_footprint=0.0)
    for seed in range(10):
        fp = generate_floorplan(seed, cfg)
        assert _count(fp, sem.BEDROOM) == 3 and _count(fp, sem.BATHROOM) == 1 and not plan_problems(fp)
    with pytest.raises(UserError, match="ProceduralConfig.preset: must be one of lifull, corridor, got 'x'"):
        ProceduralConfig(preset="x").validate()
    with pytest.raises(UserError, match="ProceduralConfig.height/width"):
        generate_floorplan(0, ProceduralConfig(height=192, width=192))
    with pytest.raises(UserError, match="ProceduralConfig.height/width"):
        ProceduralConfig(width=4096).validate()
    bad = (("bedrooms", (0, 2)), ("wet_rooms", (3, 2)), ("closets", (0, 7)), ("balconies", (0, 3)),
           ("p_rect_footprint", 1.5), ("exterior_wall", 0), ("interior_wall", 5), ("door_width", (12, 30)),
           ("front_door_width", (2, 18)), ("footprint_fraction", (0.5, 0.4)), ("margin", 1),
           ("max_attempts", 0))
    for field, value in bad:
        with pytest.raises(UserError, match=f"ProceduralConfig.{field}"):
            generate_floorplan(0, ProceduralConfig(**{field: value}))
    with pytest.raises(UserError, match="no valid corridor plan for seed 0 in 1 attempts"):
        generate_floorplan(0, ProceduralConfig(preset="corridor", max_attempts=1,
                                               footprint_fraction=(0.85, 0.9)))
    assert ProceduralConfig.from_dict(cfg.to_dict()) == cfg
    from_json = ProceduralConfig(**json.loads(json.dumps(dataclasses.asdict(cfg))))  # lists become tuples
    assert from_json == cfg and hash(from_json) == hash(cfg)
    with pytest.raises(UserError, match="unknown key"):
        ProceduralConfig.from_dict({"rooms": 3})
