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

from semsight_bench import semantics as sem
from semsight_bench.floorplans.types import Floorplan

#: Classes whose area fraction (of the footprint) is reported: everything except outside.
AREA_CLASSES = tuple(range(sem.NUM_CLASSES - 1))


def _summary(values: list[float]) -> dict[str, float]:
    arr = np.asarray(values, np.float64)
    if arr.size == 0:
        return {"mean": 0.0, "min": 0.0, "max": 0.0}
    return {"mean": float(arr.mean()), "min": float(arr.min()), "max": float(arr.max())}


def room_counts(plan: Floorplan) -> np.ndarray:
    """Rooms per room class (6,): distinct instance ids per class; 8-connected components where ids are missing."""
    lab, inst = plan.labels, plan.instances
    counts = np.zeros(sem.NUM_ROOM_CLASSES, np.int64)
    room = lab < sem.NUM_ROOM_CLASSES
    with_id = room & (inst > 0)
    if with_id.any():
        keys = np.unique(lab[with_id].astype(np.int64) * (1 << 32) + inst[with_id].astype(np.int64))
        counts += np.bincount((keys >> 32).astype(np.int64), minlength=sem.NUM_ROOM_CLASSES)
    no_id = room & (inst == 0)
    if no_id.any():
        for cls in np.unique(lab[no_id]):
            n, _ = cv2.connectedComponents(((lab == cls) & no_id).astype(np.uint8), connectivity=8)
            counts[cls] += n - 1
    return counts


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


def floorplan_stats(plans: Iterable[Floorplan]) -> dict:
    """Statistics of a set of plans (JSON-serialisable dict; see docs/sections/floorplans.md for keys)."""
    per_class: list[list[int]] = [[] for _ in sem.ROOM_CLASSES]
    area: list[list[float]] = [[] for _ in AREA_CLASSES]
    doors, front_doors, foot_frac, corners, deficit, totals = [], [], [], [], [], []
    digests = set()
    n = 0
    sources: Counter[str] = Counter()
    for plan in plans:
        n += 1
        sources[plan.source] += 1
        lab = plan.labels
        digests.add(hashlib.sha1(lab.tobytes() + str(lab.shape).encode()).hexdigest())
        counts = room_counts(plan)
        for c in sem.ROOM_CLASSES:
            per_class[c].append(int(counts[c]))
        totals.append(int(counts.sum()))
        hist = np.bincount(lab.ravel(), minlength=sem.NUM_CLASSES)
        foot = int(hist[:sem.OUTSIDE].sum())
        foot_frac.append(foot / lab.size)
        for c in AREA_CLASSES:
            area[c].append(hist[c] / foot if foot else 0.0)
        doors.append(cv2.connectedComponents((lab == sem.DOORWAY).astype(np.uint8), connectivity=8)[0] - 1)
        front_doors.append(cv2.connectedComponents((lab == sem.ENTRANCE_DOOR).astype(np.uint8), connectivity=8)[0] - 1)
        k, d = footprint_shape(lab)
        corners.append(k)
        deficit.append(d)
    count_hist = {sem.CLASS_NAMES[c]: {str(k): v for k, v in sorted(Counter(per_class[c]).items())}
                  for c in sem.ROOM_CLASSES}
    return {
        "plans": n,
        "distinct_plans": len(digests),
        "sources": dict(sources),
        "rooms_per_plan": {sem.CLASS_NAMES[c]: _summary(per_class[c]) for c in sem.ROOM_CLASSES},
        "rooms_total": _summary(totals),
        "room_count_histogram": count_hist,
        "area_fraction_of_footprint": {sem.CLASS_NAMES[c]: float(np.mean(area[c])) if n else 0.0 for c in AREA_CLASSES},
        "interior_doors_per_plan": _summary(doors),
        "front_doors_per_plan": _summary(front_doors),
        "footprint_fraction": _summary(foot_frac),
        "footprint_corners_histogram": {str(k): v for k, v in sorted(Counter(corners).items())},
        "non_rectangular_share": float(np.mean([k > 4 for k in corners])) if n else 0.0,
        "hull_deficit": _summary(deficit),
    }


def format_stats_table(stats: dict) -> str:
    """Human-readable table of `floorplan_stats` output."""
    lines = [f"plans: {stats['plans']} ({stats['distinct_plans']} distinct)  sources: "
             + ", ".join(f"{k}={v}" for k, v in stats["sources"].items())]
    lines.append("")
    lines.append(f"{'room class':<14}{'rooms/plan mean':>16}{'min':>6}{'max':>6}  {'area % footprint':>16}  count histogram")
    for name, s in stats["rooms_per_plan"].items():
        hist = " ".join(f"{k}:{v}" for k, v in stats["room_count_histogram"][name].items())
        lines.append(f"{name:<14}{s['mean']:>16.2f}{s['min']:>6.0f}{s['max']:>6.0f}  "
                     f"{100 * stats['area_fraction_of_footprint'][name]:>15.1f}%  {hist}")
    for name in ("doorway", "wall", "entrance_door"):
        lines.append(f"{name:<14}{'':>16}{'':>6}{'':>6}  {100 * stats['area_fraction_of_footprint'][name]:>15.1f}%")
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
    return "\n".join(lines)
