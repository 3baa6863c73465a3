"""Statistics of a set of floorplans, so procedural plans can be compared with real (RPLAN) ones.

Everything is computed from the arrays (labels and instances), never from generator metadata,
so the same numbers are meaningful for both sources.
"""

from __future__ import annotations

import hashlib
from collections import Counter
from collections.abc import Iterable

import cv2
import numpy as np
from scipy import ndimage

from semsight_bench import semantics as sem
from semsight_bench.floorplans.frame import footprint_box, footprint_size
from semsight_bench.floorplans.types import Floorplan

#: Classes whose area fraction (of the footprint) is reported: everything except outside.
AREA_CLASSES = tuple(range(sem.NUM_CLASSES - 1))


def _summary(values: list[float] | np.ndarray) -> dict[str, float]:
    arr = np.asarray(values, np.float64)
    if arr.size == 0:
        return {"mean": 0.0, "min": 0.0, "max": 0.0}
    return {"mean": float(arr.mean()), "min": float(arr.min()), "max": float(arr.max())}


def _mean(values: list | np.ndarray) -> float:
    """Mean of ``values`` (a share when they are bools); 0 when there are none."""
    return float(np.mean(values)) if len(values) else 0.0


def room_counts(plan: Floorplan) -> np.ndarray:
    """Rooms per room class (6,): distinct instance ids per class; 8-connected components where ids are
    missing."""
    lab, inst = plan.labels, plan.instances
    counts = np.zeros(sem.NUM_ROOM_CLASSES, np.int64)
    room = lab < sem.NUM_ROOM_CLASSES
    with_id = room & (inst > 0)
    keys = np.unique(lab[with_id].astype(np.int64) * (1 << 32) + inst[with_id].astype(np.int64))
    counts += np.bincount((keys >> 32).astype(np.int64), minlength=sem.NUM_ROOM_CLASSES)
    no_id = room & (inst == 0)
    for cls in np.unique(lab[no_id]):
        counts[cls] += _components8((lab == cls) & no_id)[0] - 1
    return counts


def _components8(mask: np.ndarray) -> tuple[int, np.ndarray]:
    """(count including the background, label map) of the 8-connected components of a bool mask."""
    return cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)


def footprint_shape(labels: np.ndarray) -> tuple[int, float]:
    """(polygon corners of the largest footprint contour, convex-hull deficit 1 - area / hull area)."""
    foot = (labels != sem.OUTSIDE).astype(np.uint8)
    contours, _ = cv2.findContours(foot, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return 0, 0.0
    c = max(contours, key=cv2.contourArea)
    corners = len(cv2.approxPolyDP(c, 1.5, True))  # drops the 1 px diagonal steps of traced concave corners
    hull = cv2.contourArea(cv2.convexHull(c))
    return corners, float(1.0 - cv2.contourArea(c) / hull) if hull > 0 else 0.0


#: How far (px) from a door's cells a room may lie and still count as one of its sides (R2V doors cut 5 px).
DOOR_REACH = 3
#: A living_room instance nowhere wider than this (px, inscribed width) is counted as a corridor (~2 m).
CORRIDOR_MAX_WIDTH = 30
#: A room filling less than this share of its bounding box counts as non-rectangular (L-shapes, notches).
RECT_FILL = 0.92


def _door_sides(door_cc: np.ndarray, inst: np.ndarray) -> dict[int, set[int]]:
    """Room instances within DOOR_REACH px (4 directions) of each door component: {door id: {instances}}."""
    H, W = inst.shape
    rr, cc = np.nonzero(door_cc)
    keys = []
    for d in range(1, DOOR_REACH + 1):
        for dy, dx in ((-d, 0), (d, 0), (0, -d), (0, d)):
            r, c = rr + dy, cc + dx
            ok = (r >= 0) & (r < H) & (c >= 0) & (c < W)
            i = inst[r[ok], c[ok]].astype(np.int64)
            k = door_cc[rr[ok], cc[ok]].astype(np.int64)
            keys.append((k << 32 | i)[i > 0])
    sides: dict[int, set[int]] = {}
    for key in np.unique(np.concatenate(keys)).tolist():
        sides.setdefault(key >> 32, set()).add(key & 0xFFFFFFFF)
    return sides


def door_graph(plan: Floorplan) -> tuple[dict[int, set[int]], set[int]]:
    """(adjacency {instance: neighbour instances}, instances the front door opens onto).

    Edges are interior doors (the rooms on its sides) and open connections (two instances touching
    without a wall, e.g. R2V's split living-dining-kitchen). Computed from the arrays only.
    """
    lab, inst = plan.labels, plan.instances
    ids = np.unique(inst[inst > 0]).tolist()
    adj: dict[int, set[int]] = {i: set() for i in ids}
    for rooms in _door_sides(_components8(lab == sem.DOORWAY)[1], inst).values():
        for a in rooms:
            adj[a] |= rooms - {a}
    for a, b in ((inst[:, :-1], inst[:, 1:]), (inst[:-1, :], inst[1:, :])):
        touch = (a != b) & (a > 0) & (b > 0)
        for x, y in np.unique(np.stack([a[touch], b[touch]], 1).astype(np.int64), axis=0).tolist():
            adj[x].add(y)
            adj[y].add(x)
    front: set[int] = set()
    for rooms in _door_sides(_components8(lab == sem.ENTRANCE_DOOR)[1], inst).values():
        front |= rooms
    return adj, front


def graph_depths(adj: dict[int, set[int]], front: set[int]) -> dict[int, int]:
    """Door-graph depth of every reachable room: 1 for rooms the front door opens onto (BFS)."""
    depth = {r: 1 for r in front if r in adj}
    frontier = list(depth)
    while frontier:
        nxt = []
        for r in frontier:
            for o in adj[r]:
                if o not in depth:
                    depth[o] = depth[r] + 1
                    nxt.append(o)
        frontier = nxt
    return depth


def room_shapes(plan: Floorplan) -> dict[int, tuple[int, int, float, float, float]]:
    """Per instance: (class, area, bbox aspect long/short, inscribed width px, area / bbox area).

    The inscribed width (2 x the largest distance to a non-room cell) tells corridors from rooms.
    """
    inst, rooms = plan.instances, plan.rooms
    if not rooms:
        return {}
    inner = inst > 0  # open connections (two instances touching without a wall) count as room edges too
    inner[:, :-1] &= ~((inst[:, :-1] != inst[:, 1:]) & (inst[:, 1:] > 0))
    inner[:-1, :] &= ~((inst[:-1, :] != inst[1:, :]) & (inst[1:, :] > 0))
    dt = cv2.distanceTransform(inner.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    width = ndimage.maximum(dt, inst, np.array([r.instance for r in rooms])) * 2.0
    out = {}
    for r, w in zip(rooms, np.atleast_1d(width).tolist(), strict=True):
        h, wd = r.bbox[2] - r.bbox[0], r.bbox[3] - r.bbox[1]
        out[r.instance] = (r.cls, r.area, max(h, wd) / max(min(h, wd), 1), float(w), r.area / (h * wd))
    return out


#: Room classes whose distance from the front door is reported (where in the plan a class tends to be).
FRONT_DISTANCE_CLASSES = (sem.BEDROOM, sem.KITCHEN, sem.BATHROOM, sem.BALCONY)


def footprint_offset(labels: np.ndarray) -> float:
    """Distance of the footprint bounding box's centre from the canvas centre, over the canvas's shorter side.

    0 for a centred plan (the R2V converter centres every plan); a plan placed at a random offset leaks no
    prior about where the building ends, a centred one does (the seen part tells where the rest lies).
    """
    box = footprint_box(labels)
    if box is None:
        return 0.0
    h, w = labels.shape
    return float(np.hypot((box[0] + box[2] - h) / 2, (box[1] + box[3] - w) / 2) / min(h, w))


def footprint_aspect(labels: np.ndarray) -> float:
    """Long / short side of the footprint's bounding box (1 = square; real Japanese apartments are ~2)."""
    h, w = footprint_size(labels)
    return float(max(h, w) / min(h, w)) if h else 0.0


def front_distances(plan: Floorplan) -> dict[int, float]:
    """Per room class of FRONT_DISTANCE_CLASSES present: mean distance of its rooms' centroids from the front
    door's, divided by the footprint bounding box's diagonal (0 = at the door, ~0.7 = the far end)."""
    lab, inst = plan.labels, plan.instances
    door = np.argwhere(lab == sem.ENTRANCE_DOOR)
    extent = footprint_size(lab)
    if door.size == 0 or not extent[0]:
        return {}
    diag = float(np.hypot(*extent))
    ids = inst.ravel()
    n = int(ids.max()) + 1
    area = np.bincount(ids, minlength=n).astype(np.float64)
    ys, xs = np.indices(lab.shape)
    cy = np.bincount(ids, weights=ys.ravel(), minlength=n) / np.maximum(area, 1)
    cx = np.bincount(ids, weights=xs.ravel(), minlength=n) / np.maximum(area, 1)
    dist = np.hypot(cy - door[:, 0].mean(), cx - door[:, 1].mean()) / diag
    cls_of = np.full(n, -1, np.int64)
    room = (ids > 0) & (lab.ravel() < sem.NUM_ROOM_CLASSES)
    cls_of[ids[room]] = lab.ravel()[room]
    return {c: float(dist[cls_of == c].mean()) for c in FRONT_DISTANCE_CLASSES if (cls_of == c).any()}


def structure_stats(plan: Floorplan) -> dict[str, float]:
    """Structural numbers of one plan (door graph, corridors, room shapes, placement); see floorplan_stats.

    ``<class>_front_distance`` keys appear only for the classes the plan has (their means are over those
    plans).
    """
    shapes = room_shapes(plan)
    adj, front = door_graph(plan)
    depth = graph_depths(adj, front)
    living = [i for i, s in shapes.items() if s[0] == sem.LIVING_ROOM]
    main = max(living, key=lambda i: shapes[i][1]) if living else None
    foot = int(np.count_nonzero(plan.labels != sem.OUTSIDE))
    rooms = [i for i, s in shapes.items() if s[0] != sem.BALCONY]
    others = [i for i in rooms if shapes[i][0] != sem.LIVING_ROOM and adj[i]]
    corridors = [i for i in living if shapes[i][3] <= CORRIDOR_MAX_WIDTH]
    return {
        "living_degree": float(len(adj[main])) if main is not None else 0.0,
        "main_living_share": shapes[main][1] / foot if main is not None and foot else 0.0,
        "depth_max": float(max(depth.values(), default=0)),
        "depth_mean": _mean(list(depth.values())),
        "off_living_share": _mean([not any(shapes[o][0] == sem.LIVING_ROOM for o in adj[i]) for i in others]),
        "corridors": float(len(corridors)),
        "leaf_share": _mean([len(adj[i]) == 1 for i in rooms]),
        "aspect_mean": _mean([shapes[i][2] for i in rooms]),
        "non_rect_room_share": _mean([shapes[i][4] < RECT_FILL for i in rooms]),
        "unreached_rooms": float(len([i for i in shapes if i not in depth])),
        "footprint_aspect": footprint_aspect(plan.labels),
        "footprint_offset": footprint_offset(plan.labels),
        "one_bedroom_share": float(sum(s[0] == sem.BEDROOM for s in shapes.values()) <= 1),
    } | {f"{sem.CLASS_NAMES[c]}_front_distance": d for c, d in front_distances(plan).items()}


def floorplan_stats(plans: Iterable[Floorplan]) -> dict:
    """Statistics of a set of plans (JSON-serialisable dict; see docs/floorplans.md for keys)."""
    counts: list[np.ndarray] = []  # rooms per class, one row per plan
    area: list[np.ndarray] = []  # area fraction of the footprint per AREA_CLASSES class, one row per plan
    doors, front_doors, foot_frac, corners, deficit = [], [], [], [], []
    structure: dict[str, list[float]] = {}
    digests = set()
    sources: Counter[str] = Counter()
    for plan in plans:
        sources[plan.source] += 1
        lab = plan.labels
        digests.add(hashlib.sha1(lab.tobytes() + str(lab.shape).encode()).hexdigest())
        counts.append(room_counts(plan))
        hist = np.bincount(lab.ravel(), minlength=sem.NUM_CLASSES)[:sem.OUTSIDE]  # = AREA_CLASSES
        foot = int(hist.sum())
        foot_frac.append(foot / lab.size)
        area.append(hist / foot if foot else np.zeros(len(AREA_CLASSES)))
        doors.append(_components8(lab == sem.DOORWAY)[0] - 1)
        front_doors.append(_components8(lab == sem.ENTRANCE_DOOR)[0] - 1)
        k, d = footprint_shape(lab)
        corners.append(k)
        deficit.append(d)
        for key, value in structure_stats(plan).items():
            structure.setdefault(key, []).append(value)
    n = len(foot_frac)
    per_class = np.reshape(counts, (n, sem.NUM_ROOM_CLASSES)).T
    area_of = np.reshape(area, (n, len(AREA_CLASSES))).T
    count_hist = {sem.CLASS_NAMES[c]: {str(k): v for k, v in sorted(Counter(per_class[c].tolist()).items())}
                  for c in sem.ROOM_CLASSES}
    return {
        "plans": n,
        "distinct_plans": len(digests),
        "sources": dict(sources),
        "rooms_per_plan": {sem.CLASS_NAMES[c]: _summary(per_class[c]) for c in sem.ROOM_CLASSES},
        "rooms_total": _summary(per_class.sum(0)),
        "room_count_histogram": count_hist,
        "area_fraction_of_footprint": {sem.CLASS_NAMES[c]: _mean(area_of[c]) for c in AREA_CLASSES},
        "interior_doors_per_plan": _summary(doors),
        "front_doors_per_plan": _summary(front_doors),
        "footprint_fraction": _summary(foot_frac),
        "footprint_corners_histogram": {str(k): v for k, v in sorted(Counter(corners).items())},
        "non_rectangular_share": _mean([k > 4 for k in corners]),
        "hull_deficit": _summary(deficit),
        "structure": {k: _summary(v) for k, v in structure.items()},
        "plans_with_corridor": _mean([c > 0 for c in structure.get("corridors", [])]),
        "depth_histogram": {str(k): v for k, v in
                            sorted(Counter(int(d) for d in structure.get("depth_max", [])).items())},
    }


def format_stats_table(stats: dict) -> str:
    """Human-readable table of `floorplan_stats` output."""
    lines = [f"plans: {stats['plans']} ({stats['distinct_plans']} distinct)  sources: "
             + ", ".join(f"{k}={v}" for k, v in stats["sources"].items()), "",
             f"{'room class':<14}{'rooms/plan mean':>16}{'min':>6}{'max':>6}  {'area % footprint':>16}  "
             "count histogram"]
    for name, s in stats["rooms_per_plan"].items():
        hist = " ".join(f"{k}:{v}" for k, v in stats["room_count_histogram"][name].items())
        lines.append(f"{name:<14}{s['mean']:>16.2f}{s['min']:>6.0f}{s['max']:>6.0f}  "
                     f"{100 * stats['area_fraction_of_footprint'][name]:>15.1f}%  {hist}")
    for name in ("doorway", "wall", "entrance_door"):
        lines.append(f"{name:<14}{'':>16}{'':>6}{'':>6}  "
                     f"{100 * stats['area_fraction_of_footprint'][name]:>15.1f}%")
    lines.append("")
    for key, label, scale, unit in (("rooms_total", "rooms per plan", 1, ""),
                                    ("interior_doors_per_plan", "interior doors per plan", 1, ""),
                                    ("front_doors_per_plan", "front doors per plan", 1, ""),
                                    ("footprint_fraction", "footprint % of canvas", 100, "%"),
                                    ("hull_deficit", "convex-hull deficit %", 100, "%")):
        s = stats[key]
        lines.append(f"{label:<26} mean {scale * s['mean']:7.2f}{unit}  min {scale * s['min']:7.2f}{unit}"
                     f"  max {scale * s['max']:7.2f}{unit}")
    hist = " ".join(f"{k}:{v}" for k, v in stats["footprint_corners_histogram"].items())
    lines.append(f"{'footprint corners':<26} {hist}   (4 = rectangle, 6 = L, 8+ = T/U/stepped)")
    lines.append(f"{'non-rectangular share':<26} {100 * stats['non_rectangular_share']:.1f}%")
    if "structure" in stats:
        lines.append("")
        for key, label in STRUCTURE_LABELS.items():
            if key in stats["structure"]:  # absent: a class no plan has, or a JSON file from an older version
                s = stats["structure"][key]
                lines.append(f"{label:<34} mean {s['mean']:7.3f}  min {s['min']:7.3f}  max {s['max']:7.3f}")
        lines.append(f"{'plans with a corridor':<34} {100 * stats['plans_with_corridor']:.1f}%")
        hist = " ".join(f"{k}:{v}" for k, v in stats["depth_histogram"].items())
        lines.append(f"{'door-graph depth histogram':<34} {hist}")
    return "\n".join(lines)


#: Row labels of the structural statistics (keys of ``structure_stats``).
STRUCTURE_LABELS = {
    "living_degree": "main living room door-graph degree",
    "main_living_share": "main living room share of footprint",
    "depth_max": "door-graph depth from the front door",
    "depth_mean": "mean room depth",
    "off_living_share": "rooms not opening onto living/corr.",
    "corridors": "corridor-like living_room instances",
    "leaf_share": "rooms with one connection",
    "aspect_mean": "room bbox aspect (long/short)",
    "non_rect_room_share": "non-rectangular room share",
    "unreached_rooms": "rooms without a door-graph path",
    "footprint_aspect": "footprint bbox aspect (long/short)",
    "footprint_offset": "footprint bbox centre offset / canvas side",
    "one_bedroom_share": "plans with at most one bedroom",
    **{f"{sem.CLASS_NAMES[c]}_front_distance": f"{sem.CLASS_NAMES[c]} distance from front door / diagonal"
       for c in FRONT_DISTANCE_CLASSES},
}


def comparison_rows(stats: dict) -> list[tuple[str, str]]:
    """(label, formatted value) rows of the side-by-side comparison, for one ``floorplan_stats`` result."""
    rows = [("plans", f"{stats['plans']}"), ("rooms per plan (min-max)",
            f"{stats['rooms_total']['mean']:.2f} "
            f"({stats['rooms_total']['min']:.0f}-{stats['rooms_total']['max']:.0f})")]
    for name in ("bedroom", "living_room", "kitchen", "bathroom", "balcony", "storage"):
        rows.append((f"{name} per plan / % footprint", f"{stats['rooms_per_plan'][name]['mean']:.2f} / "
                     f"{100 * stats['area_fraction_of_footprint'][name]:.1f}%"))
    rows.append(("interior doors per plan", f"{stats['interior_doors_per_plan']['mean']:.2f}"))
    rows.append(("footprint % of canvas", f"{100 * stats['footprint_fraction']['mean']:.1f}%"))
    rows.append(("rectangular footprints", f"{100 * (1 - stats['non_rectangular_share']):.1f}%"))
    rows.append(("convex-hull deficit", f"{100 * stats['hull_deficit']['mean']:.1f}%"))
    st = stats.get("structure", {})
    for key, label in STRUCTURE_LABELS.items():
        if key in st:
            pct = key.endswith("share")
            v = st[key]["mean"]
            rows.append((label, f"{100 * v:.1f}%" if pct else f"{v:.2f}"))
    if st:
        rows.append(("plans with a corridor", f"{100 * stats['plans_with_corridor']:.1f}%"))
    return rows


def format_comparison(named: dict[str, dict]) -> str:
    """Side-by-side table (plain text, Markdown-compatible) of several ``floorplan_stats`` results."""
    cols = {name: dict(comparison_rows(s)) for name, s in named.items()}
    labels = [label for label, _ in comparison_rows(next(iter(named.values())))]
    widths = [max(len(name), 14) for name in named]
    lines = ["| statistic | " + " | ".join(f"{n:>{w}}" for n, w in zip(named, widths, strict=True)) + " |",
             "|---|" + "|".join("---:" for _ in named) + "|"]
    for label in labels:
        lines.append(f"| {label} | " + " | ".join(f"{cols[n].get(label, '-'):>{w}}"
                                                  for n, w in zip(named, widths, strict=True)) + " |")
    return "\n".join(lines)
