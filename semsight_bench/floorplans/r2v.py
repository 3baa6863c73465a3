"""Raster-to-Vector (R2V) floorplan annotations -> `Floorplan` (docs/floorplans.md, "Real floorplans (R2V)").

An R2V file holds tab-separated rows ``x_min y_min x_max y_max category [d1 [d2]]`` in the original
image's pixels: ``wall`` and ``door`` segments, room boxes, icon boxes (``entrance``, ``stairs``, ...).
The conversion, each step's rules documented there:

* **Scale** from the doors alone (a robot knows how wide a door is): the median usable door row
  becomes ``DOOR_PX`` px, on a square canvas of the plan's own (where it lies on an episode canvas is
  the frame's business); a footprint extent over ``max_extent`` is refused, as the last check.
* **Walls** ``INTERIOR_WALL`` px, the exterior ones one pixel thicker; the outside is what floods from
  the border. **Rooms** are the enclosed regions, classed by the room boxes in them (several classes
  split by the nearest box). **Doors** cut the wall under them; the **front door** is the exterior
  door nearest the entrance box, with fallbacks. A two-**floor** file keeps the entrance's floor.
* **Refusals** are one-line `UserError`s: malformed rows, no walls or usable door, leaking walls,
  no room or front door, rooms unreachable from it (doorless storage exempt), too large a footprint.

The layout id is the file path relative to the dataset root without ``.txt``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy import ndimage

from semsight_bench import semantics as sem
from semsight_bench.errors import UserError
from semsight_bench.floorplans.frame import FrameConfig, footprint_size
from semsight_bench.floorplans.types import Floorplan

#: R2V room category -> channel class (the labelling rules of docs/floorplans.md).
ROOM_MAP: dict[str, int] = {
    "bedroom": sem.BEDROOM,
    "living_room": sem.LIVING_ROOM,
    "corridor": sem.LIVING_ROOM,
    "kitchen": sem.KITCHEN,
    "bathroom": sem.BATHROOM,
    "restroom": sem.BATHROOM,
    "washing_room": sem.BATHROOM,
    "balcony": sem.BALCONY,
    "closet": sem.STORAGE,
    "PS": sem.STORAGE,
}
ICONS = frozenset({"bathtub", "cooking_counter", "toilet", "washing_basin", "special", "stairs", "entrance",
                   "point"})

#: Median door width (px) a plan is scaled to: RPLAN's interior doors (the generator draws 12-16 px).
DOOR_PX = 14.0
#: Door rows shorter than this (file px) are dots or slips of the pen, not doors.
MIN_DOOR_ROW = 4.0
#: Free px around the wall box on the plan's own canvas; the canvas side is a multiple of CANVAS_STEP.
MARGIN = 8
CANVAS_STEP = 8
#: Largest footprint extent (px) accepted by default: the default frame's (half its canvas).
MAX_EXTENT = FrameConfig().max_extent
INTERIOR_WALL = 2  # px per wall segment; exterior walls get one more pixel inwards (3 px, as RPLAN)
DOOR_BAND = 2.6  # half-width (px) of the band along a door segment whose wall pixels it cuts
SLIVER_AREA = 24  # px: a smaller region without a room box is the gap between two walls, painted wall
FALLBACK_DOOR = 14  # side (px) of an opening cut where no annotated door serves
FLOOR_SHARE = 0.05  # a disjoint wall component spanning this share of the wall box is a floor of its own
SNAP_DIST = 4.0  # px: a door this close to a parallel, overlapping wall is moved onto its line
MAX_INFERRED_DOORS = 1  # doorways opened per plan for rooms no annotated door reaches


@dataclass
class R2VRows:
    """The rows of one file, grouped: segments (N,4) as x0,y0,x1,y1; boxes (N,4) as x0,y0,x1,y1."""

    walls: np.ndarray
    doors: np.ndarray
    room_boxes: np.ndarray
    room_classes: np.ndarray  # channel class per room box
    room_names: list[str]
    entrances: np.ndarray


def parse_r2v(path: str | Path) -> R2VRows:
    """Read one R2V file; a malformed row raises UserError naming the file and line."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: file not found" if not path.exists() else f"{path}: not a file")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise UserError(f"{path}: not a text file ({exc.reason})") from exc
    by_cat: dict[str, list[list[float]]] = {"wall": [], "door": [], "entrance": []}
    boxes, names = [], []
    for lineno, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) < 5 or len(parts) > 7:
            raise UserError(f"{path}:{lineno}: expected 'x_min y_min x_max y_max category [d1 d2]', "
                            f"got {len(parts)} fields")
        try:
            coords = [float(v) for v in parts[:4]]
        except ValueError:
            raise UserError(f"{path}:{lineno}: coordinates must be numbers, "
                            f"got {' '.join(parts[:4])!r}") from None
        if not all(math.isfinite(v) for v in coords):
            raise UserError(f"{path}:{lineno}: coordinates must be finite numbers")
        cat = parts[4]
        if cat in ROOM_MAP:
            boxes.append(coords)
            names.append(cat)
        elif cat in by_cat:
            by_cat[cat].append(coords)
        elif cat not in ICONS:
            raise UserError(f"{path}:{lineno}: unknown category {cat!r}")
    if not by_cat["wall"]:
        raise UserError(f"{path}: no wall rows")

    def arr(rows: list) -> np.ndarray:
        return np.asarray(rows, np.float64).reshape(-1, 4)

    return R2VRows(arr(by_cat["wall"]), arr(by_cat["door"]), _sorted_boxes(arr(boxes)),
                   np.asarray([ROOM_MAP[n] for n in names], np.int64), names,
                   _sorted_boxes(arr(by_cat["entrance"])))


def _sorted_boxes(b: np.ndarray) -> np.ndarray:
    """Boxes with (x_min, y_min) <= (x_max, y_max) whatever order the file gives."""
    return np.concatenate([np.minimum(b[:, :2], b[:, 2:]), np.maximum(b[:, :2], b[:, 2:])], axis=1)


def door_scale(rows: R2VRows, path: Path) -> float:
    """Canvas px per file px that gives the plan's median usable door row ``DOOR_PX`` px (the scale rule)."""
    d = rows.doors
    lengths = np.hypot(d[:, 2] - d[:, 0], d[:, 3] - d[:, 1])
    usable = lengths[lengths >= MIN_DOOR_ROW]
    if usable.size == 0:
        why = ("no door rows" if len(d) == 0
               else f"no usable door rows (all {len(d)} shorter than {MIN_DOOR_ROW:g} px)")
        raise UserError(f"{path}: {why} to set the physical scale from")
    return DOOR_PX / float(np.median(usable))


def plan_transform(walls: np.ndarray, scale: float) -> tuple[np.ndarray, int]:
    """(offset, size): canvas = file * scale + offset, on the square size x size canvas fitting the walls."""
    pts = walls.reshape(-1, 2) * scale
    lo, hi = pts.min(0), pts.max(0)
    size = CANVAS_STEP * math.ceil((float((hi - lo).max()) + 2 * MARGIN) / CANVAS_STEP)
    return size / 2.0 - (lo + hi) / 2.0, size


def check_max_extent(max_extent: int | None) -> None:
    """UserError unless ``max_extent`` is a positive whole number of px or None (no limit)."""
    if max_extent is None:
        return
    if isinstance(max_extent, bool) or not isinstance(max_extent, (int, np.integer)) or max_extent < 1:
        raise UserError("max_extent must be a positive whole number of px (or None for no limit), "
                        f"got {max_extent!r}")


def _segment_polys(segs: np.ndarray, half_width: float, shrink: float = 0.0) -> list[np.ndarray]:
    """Rectangles (4 corners, fixed-point x16) around segments, optionally shortened at both ends."""
    p0, p1 = segs[:, :2], segs[:, 2:]
    d = p1 - p0
    length = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-6)[:, None]
    u = d / length
    n = np.stack([-u[:, 1], u[:, 0]], 1) * half_width
    a, b = p0 + u * np.minimum(shrink, length / 2), p1 - u * np.minimum(shrink, length / 2)
    corners = np.stack([a + n, b + n, b - n, a - n], 1) - 0.5  # pixel centres sit at integer + 0.5
    return [np.round(c * 16).astype(np.int32) for c in corners]


def draw_walls(walls: np.ndarray, size: int, thickness: int = INTERIOR_WALL) -> np.ndarray:
    """Bool (size,size) wall mask of canvas-space segments drawn ``thickness`` px wide (square ends)."""
    mask = np.zeros((size, size), np.uint8)
    # cv2 fills every pixel whose centre lies on the polygon's closed outline, so a rectangle
    # (t - 1) px wide covers t pixel rows; ends are extended by t/2 so corner joints close.
    polys = _segment_polys(walls, (thickness - 1) / 2.0, shrink=-thickness / 2.0)
    cv2.fillPoly(mask, polys, 1, lineType=cv2.LINE_8, shift=4)
    return mask.astype(bool)


def snap_doors(doors: np.ndarray, walls: np.ndarray, max_dist: float = SNAP_DIST) -> np.ndarray:
    """Doors moved onto the nearest parallel, overlapping wall line within ``max_dist`` (canvas px).

    R2V door segments are drawn beside their wall as often as on it (up to a few px after scaling);
    projecting them onto the wall's line makes the opening cut through the whole wall.
    """
    if len(doors) == 0:
        return doors
    w0, w1 = walls[:, :2], walls[:, 2:]
    wd = w1 - w0
    wlen = np.maximum(np.hypot(wd[:, 0], wd[:, 1]), 1e-6)
    wu = wd / wlen[:, None]
    out = doors.copy()
    for i, (d0, d1) in enumerate(zip(doors[:, :2], doors[:, 2:], strict=True)):
        dd = d1 - d0
        du = dd / max(float(np.hypot(*dd)), 1e-6)
        parallel = np.abs(wu @ du) >= math.cos(math.radians(10))
        t0, t1 = ((d0 - w0) * wu).sum(1), ((d1 - w0) * wu).sum(1)
        overlap = (np.maximum(t0, t1) > 0) & (np.minimum(t0, t1) < wlen)
        mid = (d0 + d1) / 2 - w0
        dist = np.abs(mid[:, 0] * wu[:, 1] - mid[:, 1] * wu[:, 0])
        ok = parallel & overlap & (dist <= max_dist)
        if ok.any():
            k = int(np.argmin(np.where(ok, dist, np.inf)))
            out[i, :2] = w0[k] + t0[k] * wu[k]
            out[i, 2:] = w0[k] + t1[k] * wu[k]
    return out


def _components(mask: np.ndarray) -> tuple[int, np.ndarray]:
    return cv2.connectedComponents(mask.astype(np.uint8), connectivity=4)


def _grow(mask: np.ndarray, k: int) -> np.ndarray:
    """Bool ``mask`` dilated by a ``k`` x ``k`` square."""
    return cv2.dilate(mask.astype(np.uint8), np.ones((k, k), np.uint8)).astype(bool)


def _box_pixels(box: np.ndarray, size: int) -> tuple[slice, slice]:
    c0, r0 = np.clip(np.floor(box[:2]).astype(int), 0, size - 1)
    c1, r1 = np.clip(np.ceil(box[2:]).astype(int), c0 + 1, size)
    return slice(r0, r1), slice(c0, c1)


def _point_box_distance(pts: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(P,B) Euclidean distances from points (x,y) to axis-aligned boxes."""
    dx = np.maximum(np.maximum(boxes[None, :, 0] - pts[:, None, 0], pts[:, None, 0] - boxes[None, :, 2]), 0)
    dy = np.maximum(np.maximum(boxes[None, :, 1] - pts[:, None, 1], pts[:, None, 1] - boxes[None, :, 3]), 0)
    return np.hypot(dx, dy)


@dataclass
class _Canvas:
    """The rasterised walls of one plan: wall mask, outside mask, 4-connected regions inside."""

    walls: np.ndarray
    outside: np.ndarray
    regions: np.ndarray
    n_regions: int


def _rasterise(walls: np.ndarray, size: int) -> _Canvas:
    thin = draw_walls(walls, size)
    _, comp = _components(~thin)
    edge = np.concatenate([comp[0], comp[-1], comp[:, 0], comp[:, -1]])
    outside = np.isin(comp, edge[edge > 0]) & ~thin  # free components touching the border
    thick = thin | (_grow(thin & _grow(outside, 5), 3) & ~outside)
    n, regions = _components(~thick & ~outside)
    return _Canvas(thick, outside, regions, n)


def _box_region(canvas: _Canvas, box: np.ndarray, size: int) -> int:
    """Region id of a room box (-1 outside, 0 none): the one at its centre, else the one covering most."""
    cx, cy = (box[:2] + box[2:]) / 2.0
    r, c = min(max(int(cy), 0), size - 1), min(max(int(cx), 0), size - 1)
    if canvas.regions[r, c] > 0:
        return int(canvas.regions[r, c])
    if canvas.outside[r, c]:
        return -1
    rs, cs = _box_pixels(box, size)
    ids = canvas.regions[rs, cs].ravel()
    ids = ids[ids > 0]
    if ids.size:
        return int(np.bincount(ids).argmax())
    return -1 if canvas.outside[rs, cs].any() else 0


def select_floor(rows: R2VRows, path: Path, scale: float | None = None) -> tuple[R2VRows, int]:
    """Keep the floor holding the entrance when walls form several disjoint floor-sized components.

    ``scale`` (canvas px per file px) defaults to the plan's door scale (`door_scale`).
    """
    scale = door_scale(rows, path) if scale is None else scale
    offset, size = plan_transform(rows.walls, scale)
    off4 = np.tile(offset, 2)
    mask = draw_walls(rows.walls * scale + off4, size)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    x, y, w, h = stats[1:, 0], stats[1:, 1], stats[1:, 2], stats[1:, 3]
    total = (x + w).max() - x.min(), (y + h).max() - y.min()
    big = np.nonzero(w * h >= FLOOR_SHARE * total[0] * total[1])[0]
    boxes = np.stack([x[big], y[big], x[big] + w[big], y[big] + h[big]], 1).astype(np.float64)
    b0, b1 = boxes[:, None], boxes[None, :]  # every pair of boxes
    overlap = ((b0[..., 0] < b1[..., 2]) & (b1[..., 0] < b0[..., 2]) & (b0[..., 1] < b1[..., 3])
               & (b1[..., 1] < b0[..., 3]))
    np.fill_diagonal(overlap, False)
    disjoint = np.flatnonzero(~overlap.any(1))
    if len(disjoint) < 2:
        return rows, 1
    floor_boxes = boxes[disjoint]
    ent = rows.entrances * scale + off4
    holds = (_point_box_distance((ent[:, :2] + ent[:, 2:]) / 2, floor_boxes) <= 1.0).any(0)
    if holds.sum() != 1:
        raise UserError(f"{path}: multi-floor plan ({len(disjoint)} disjoint wall components) without one "
                        "entrance to choose the floor")
    grown = floor_boxes[int(np.argmax(holds))] + np.array([-2.0, -2.0, 2.0, 2.0])
    keep = (grown - off4) / scale

    def inside(b: np.ndarray) -> np.ndarray:
        c = (b[:, :2] + b[:, 2:]) / 2
        return (c[:, 0] >= keep[0]) & (c[:, 0] <= keep[2]) & (c[:, 1] >= keep[1]) & (c[:, 1] <= keep[3])

    sel = inside(rows.room_boxes)
    kept = R2VRows(rows.walls[inside(rows.walls)], rows.doors[inside(rows.doors)], rows.room_boxes[sel],
                   rows.room_classes[sel], [nm for nm, s in zip(rows.room_names, sel, strict=True) if s],
                   rows.entrances[inside(rows.entrances)])
    return kept, len(disjoint)


def convert_r2v(rows: R2VRows, path: Path, plan_id: str, max_inferred_doors: int = MAX_INFERRED_DOORS,
                max_extent: int | None = MAX_EXTENT) -> Floorplan:
    """Rasterise parsed rows into a validated Floorplan at physical scale (docs/floorplans.md's rules)."""
    check_max_extent(max_extent)
    scale = door_scale(rows, path)
    rows, floors = select_floor(rows, path, scale)
    offset, size = plan_transform(rows.walls, scale)
    off4 = np.tile(offset, 2)
    walls_px = rows.walls * scale + off4
    canvas = _rasterise(walls_px, size)
    if canvas.n_regions <= 1:
        raise UserError(f"{path}: walls leak (no enclosed space: the outside floods everything)")
    boxes = rows.room_boxes * scale + off4
    region_of = np.array([_box_region(canvas, b, size) for b in boxes], np.int64)
    leaked = [nm for nm, r, c in zip(rows.room_names, region_of, rows.room_classes, strict=True)
              if r == -1 and c != sem.BALCONY]
    if leaked:
        names = ", ".join(sorted(set(leaked)))
        raise UserError(f"{path}: walls leak (the outside floods room box(es): {names})")
    labels = np.full((size, size), sem.OUTSIDE, np.uint8)
    labels[canvas.walls] = sem.WALL
    instances = np.zeros((size, size), np.int32)
    unlabelled = _label_rooms(canvas, boxes, rows.room_classes, region_of, labels, instances)
    if not np.isin(labels, sem.ROOM_CLASSES).any():
        raise UserError(f"{path}: no room (nothing enclosed by the walls)")
    door_ids = _cut_doors(snap_doors(rows.doors * scale + off4, walls_px), canvas.walls, size)
    labels[door_ids > 0] = sem.DOORWAY
    rule = _front_door(canvas, rows, scale, off4, labels, instances, door_ids, path)
    voids = _fill_voids(labels, instances, unlabelled)
    inferred = 0
    while inferred < max_inferred_doors and _infer_door(labels, instances, canvas.outside):
        inferred += 1
    _check_reachable(labels, instances, path)
    extent = max(footprint_size(labels))
    if max_extent is not None and extent > max_extent:
        raise UserError(f"{path}: extent {extent} px at physical scale exceeds max_extent {max_extent}")
    meta = {"path": str(path), "scale": float(scale), "footprint_extent": extent, "front_door_rule": rule,
            "floors": floors, "voids_filled": voids, "inferred_doors": inferred,
            "room_boxes_outside": int((region_of == -1).sum())}
    return Floorplan(labels=labels, instances=instances, source="r2v", id=plan_id, meta=meta)


def _label_rooms(canvas: _Canvas, boxes: np.ndarray, classes: np.ndarray, region_of: np.ndarray,
                 labels: np.ndarray, instances: np.ndarray) -> list[int]:
    """Paint room classes and instance ids region by region (split between box classes by nearest box).

    Returns the instance ids of regions without a room box (painted living_room).
    """
    unlabelled: list[int] = []
    size = labels.shape[0]
    areas = np.bincount(canvas.regions.ravel(), minlength=canvas.n_regions)
    objs = ndimage.find_objects(canvas.regions, canvas.n_regions - 1)
    next_id = 1
    for rid in range(1, canvas.n_regions):
        sl = objs[rid - 1]  # never None: connected-component ids are contiguous
        here = canvas.regions[sl] == rid
        mine = np.nonzero(region_of == rid)[0]
        kinds = np.unique(classes[mine])
        lab, inst = labels[sl], instances[sl]
        if kinds.size == 0:
            if areas[rid] < SLIVER_AREA:
                lab[here] = sem.WALL
                continue
            lab[here], inst[here] = sem.LIVING_ROOM, next_id
            unlabelled.append(next_id)
            next_id += 1
            continue
        owner = np.zeros(here.shape, np.int64)
        if kinds.size > 1:  # several classes: each pixel to the class of the nearest box
            dist = np.empty((kinds.size, *here.shape), np.float32)
            r0, c0 = sl[0].start, sl[1].start
            for k, cls in enumerate(kinds):
                seed = np.full(here.shape, 255, np.uint8)
                for b in boxes[mine[classes[mine] == cls]]:
                    rs, cs = _box_pixels(b, size)
                    rows_in = slice(max(rs.start - r0, 0), max(rs.stop - r0, 0))
                    seed[rows_in, max(cs.start - c0, 0):max(cs.stop - c0, 0)] = 0
                    cy = min(max(int((b[1] + b[3]) / 2) - r0, 0), here.shape[0] - 1)
                    cx = min(max(int((b[0] + b[2]) / 2) - c0, 0), here.shape[1] - 1)
                    seed[cy, cx] = 0
                dist[k] = cv2.distanceTransform(seed, cv2.DIST_L2, 3)
            owner = dist.argmin(0)
        for k, cls in enumerate(kinds):
            part = here & (owner == k)
            lab[part], inst[part] = cls, next_id
            next_id += 1
    return unlabelled


def _cut_doors(doors: np.ndarray, walls: np.ndarray, size: int) -> np.ndarray:
    """(size,size) uint16 map of door openings (1-based door index) = wall pixels under each door band."""
    ids = np.zeros((size, size), np.uint16)
    for i, poly in enumerate(_segment_polys(doors, DOOR_BAND, shrink=0.5)):
        cv2.fillConvexPoly(ids, poly, i + 1, lineType=cv2.LINE_8, shift=4)
    ids[~walls] = 0
    return ids


def _front_door(canvas: _Canvas, rows: R2VRows, scale: float, off4: np.ndarray, labels: np.ndarray,
                instances: np.ndarray, door_ids: np.ndarray, path: Path) -> str:
    """Mark the front door (entrance_door); return the rule that chose it.

    The exterior door (its opening touches the outside) nearest an entrance box; without one, the exterior
    door onto a living room (else any not onto a balcony) nearest the largest living room's centre; without
    an exterior door, a ``FALLBACK_DOOR`` px opening in that room's exterior wall nearest its centre.
    """
    exterior = np.unique(door_ids[_grow(canvas.outside, 3) & (door_ids > 0)]).astype(np.int64) - 1  # 0-based
    mids = (rows.doors[:, :2] + rows.doors[:, 2:]) / 2 * scale + off4[:2]
    living = _largest_room(labels, instances, sem.LIVING_ROOM)
    if exterior.size and len(rows.entrances):
        ent = rows.entrances * scale + off4
        d = _point_box_distance(mids[exterior], ent).min(1)
        labels[door_ids == exterior[int(np.argmin(d))] + 1] = sem.ENTRANCE_DOOR
        return "entrance"
    if exterior.size:
        around = [labels[_grow(door_ids == i + 1, 5)] for i in exterior]  # the labels next to each door
        living_doors = exterior[np.array([(a == sem.LIVING_ROOM).any() for a in around])]
        not_balcony = exterior[~np.array([(a == sem.BALCONY).any() for a in around])]
        cands = living_doors if living_doors.size else not_balcony if not_balcony.size else exterior
        centre = _centre(living if living is not None else ~canvas.outside)
        pick = cands[int(np.argmin(np.hypot(*(mids[cands] - centre).T)))]
        labels[door_ids == pick + 1] = sem.ENTRANCE_DOOR
        return "exterior_door_onto_living" if living_doors.size else "exterior_door"
    if living is None:
        raise UserError(f"{path}: no front door (no exterior door and no living room to open one)")
    band = canvas.walls & _grow(living, 7) & _grow(canvas.outside, 7) & (labels == sem.WALL)
    rr, cc = np.nonzero(band)
    if rr.size == 0:
        raise UserError(f"{path}: no front door (no exterior door and the living room has no exterior wall)")
    cx, cy = _centre(living)
    k = int(np.argmin(np.hypot(cc - cx, rr - cy)))
    _open_wall(labels, band, rr[k], cc[k], sem.ENTRANCE_DOOR)
    return "exterior_wall_opening"


def _open_wall(labels: np.ndarray, band: np.ndarray, r: int, c: int, cls: int) -> None:
    """Paint ``cls`` on the ``band`` pixels of a ``FALLBACK_DOOR`` px square window at (r, c)."""
    half = FALLBACK_DOOR // 2
    window = np.zeros_like(band)
    window[max(r - half, 0):r + half, max(c - half, 0):c + half] = True
    labels[window & band] = cls


def _largest_room(labels: np.ndarray, instances: np.ndarray, cls: int) -> np.ndarray | None:
    ids = instances[labels == cls]
    if ids.size == 0:
        return None
    return (instances == np.bincount(ids).argmax()) & (labels == cls)


def _centre(mask: np.ndarray) -> np.ndarray:
    rr, cc = np.nonzero(mask)
    return np.array([cc.mean(), rr.mean()])


def _reachable(labels: np.ndarray) -> np.ndarray:
    """Bool mask of traversable pixels 4-connected to the front door."""
    _, comp = _components(sem.traversable_mask(labels))
    start = np.unique(comp[labels == sem.ENTRANCE_DOOR])
    return np.isin(comp, start[start > 0])


def _fill_voids(labels: np.ndarray, instances: np.ndarray, unlabelled: list[int]) -> int:
    """Unlabelled regions that no door reaches are voids (shafts, gaps between walls): paint them wall."""
    if not unlabelled:
        return 0
    reach = _reachable(labels)
    cand = np.isin(instances, unlabelled)
    reached = np.unique(instances[cand & reach])
    void = cand & ~np.isin(instances, reached)
    labels[void], instances[void] = sem.WALL, 0
    return len(unlabelled) - len(reached)


def _infer_door(labels: np.ndarray, instances: np.ndarray, outside: np.ndarray) -> bool:
    """Open one doorway where unreached rooms share their longest interior wall with reached ones.

    R2V omits some doors (sliding doors, doors hidden by icons); a room block that no annotated
    door reaches gets one ``FALLBACK_DOOR`` px opening in that wall. Returns whether one was cut.
    """
    reach = _reachable(labels)
    room = instances > 0
    unreached = room & ~reach & (labels != sem.STORAGE)
    if not unreached.any():
        return False
    band = (labels == sem.WALL) & ~_grow(outside, 3) & _grow(unreached, 7) & _grow(room & reach, 7)
    n, lab, stats, cents = cv2.connectedComponentsWithStats(band.astype(np.uint8), connectivity=8)
    if n <= 1:
        return False
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    rr, cc = np.nonzero(lab == k)
    j = int(np.argmin(np.hypot(cc - cents[k][0], rr - cents[k][1])))
    _open_wall(labels, band, rr[j], cc[j], sem.DOORWAY)
    return True


def _check_reachable(labels: np.ndarray, instances: np.ndarray, path: Path) -> None:
    """Every room except doorless storage must be 4-connected to the front door over traversable pixels."""
    reach = _reachable(labels)
    room = instances > 0
    ids = np.unique(instances[room])
    reached = np.unique(instances[room & reach])
    missing = np.setdiff1d(ids, reached)
    if missing.size == 0:
        return
    cls = np.zeros(int(ids.max()) + 1, np.int64)
    cls[instances[room]] = labels[room]
    bad = [sem.CLASS_NAMES[c] for c in cls[missing] if c != sem.STORAGE]
    if bad:
        raise UserError(f"{path}: room(s) not reachable from the front door: {', '.join(sorted(set(bad)))}")


def r2v_layout_id(path: Path, root: str | Path | None = None) -> str:
    """The layout id: the path relative to ``root`` without ``.txt`` (the file name alone without a root)."""
    path = Path(path)
    if root is not None:
        try:
            rel = path.resolve().relative_to(Path(root).resolve())
        except ValueError:
            raise UserError(f"{path}: not inside the dataset root {root}") from None
    else:
        rel = Path(path.name)
    return rel.with_suffix("").as_posix() if rel.suffix == ".txt" else rel.as_posix()


def load_r2v(path: str | Path, root: str | Path | None = None, *,
             max_inferred_doors: int = MAX_INFERRED_DOORS, max_extent: int | None = MAX_EXTENT) -> Floorplan:
    """Load and convert one R2V file; UserError with a one-line reason when it is malformed or refused.

    ``max_inferred_doors`` bounds the missing-door repair (0 = refuse every plan with unreached rooms);
    ``max_extent`` is the largest footprint extent accepted, in px at physical scale (None: no limit).
    """
    path = Path(path)
    return convert_r2v(parse_r2v(path), path, r2v_layout_id(path, root), max_inferred_doors, max_extent)


def list_r2v_files(root: str | Path) -> list[Path]:
    """All ``*.txt`` plan files under ``root`` (nested folders), sorted by relative path."""
    root = Path(root)
    if not root.is_dir():
        raise UserError(f"{root}: not a directory")
    files = sorted((p for p in root.rglob("*.txt") if p.is_file()),
                   key=lambda p: p.relative_to(root).as_posix())
    if not files:
        raise UserError(f"{root}: no .txt plan files")
    return files


def r2v_paths(path: str | Path) -> tuple[list[Path], Path]:
    """(files, root) for a single plan file (root = its folder) or a dataset folder."""
    path = Path(path)
    if path.is_dir():
        return list_r2v_files(path), path
    if not path.exists():
        raise UserError(f"{path}: file not found")
    return [path], path.parent


def iter_r2v(root: str | Path, files: Sequence[str | Path] | None = None, *,
             max_extent: int | None = MAX_EXTENT) -> Iterator[tuple[Path, Floorplan | str]]:
    """Yield (path, Floorplan) or (path, reason) for every file, so callers can skip bad ones.

    ``max_extent`` (px, None: no limit) is the footprint limit of `load_r2v`; an extent over it is
    one more reason.
    """
    check_max_extent(max_extent)
    paths = list_r2v_files(root) if files is None else [Path(f) for f in files]
    for p in paths:
        try:
            yield p, load_r2v(p, root, max_extent=max_extent)
        except UserError as exc:
            yield p, str(exc)

