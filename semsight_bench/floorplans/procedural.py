"""Seeded procedural generator of corridor apartments, with named presets of proportions (docs/floorplans.md).

A plan is drawn in a canonical frame: a corridor from the front door on the top exterior wall down to
the living band, one or two columns of rooms opening onto it (bedrooms with closets, a wet core,
closets, with some presets the kitchen), and at the bottom a living band with the living room, the
kitchen, sometimes a bedroom, and a balcony. A preset (``PRESETS``) is data: the room-size ranges and
layout odds of one kind of apartment. Room sizes are px at RPLAN's scale whatever the drawing board, so
a plan's size stays physical and a seed gives the same plan, trimmed, on every board.

Rooms are rectangles painted in order into an instance map; walls and doors are derived with array
operations, so painting stays vectorised. A candidate that fails validation (front door next to
outside, 4-connected reachability, minimum room areas) is redrawn from the same random stream, so a
plan is a pure function of (seed, config).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace

import cv2
import numpy as np

from semsight_bench import semantics as sem
from semsight_bench.errors import UserError
from semsight_bench.floorplans.types import Floorplan
from semsight_bench.params import build

Rect = tuple[int, int, int, int]  # (r0, c0, r1, c1), end-exclusive, canonical frame
Edge = tuple[str, int, int, int]  # ('h' | 'v', line, lo, hi): boundary line and its extent
Counts = tuple[int, int, int, int]  # bedrooms, wet rooms, closets, balconies

#: RPLAN's canvas side (px): room sizes are px at this scale, and every plan fits a square of this side.
REFERENCE_SIDE = 256
#: Smallest interior area (px) per room class a plan may have.
MIN_ROOM_AREA: dict[int, int] = {sem.BEDROOM: 900, sem.LIVING_ROOM: 2500, sem.KITCHEN: 500, sem.BATHROOM: 280,
                                 sem.BALCONY: 150, sem.STORAGE: 120}
_CORRIDOR_MIN_AREA = 700  # the corridor is a living_room instance, much smaller than the living room


@dataclass(frozen=True)
class Proportions:
    """Room-size ranges (px at RPLAN's scale, both ends included) and layout odds of one preset.

    The presets share the layout procedure and differ only here; a probability of 0 switches an
    option off without drawing anything.
    """

    bed_h: tuple[int, int]         # a column bedroom's extent along the corridor
    col_w: tuple[int, int]         # a column's depth away from the corridor
    corridor_w: tuple[int, int]
    band_d: tuple[int, int]        # the living band's depth
    kitchen_w: tuple[int, int]
    kitchen_d: tuple[int, int]     # a corner kitchen's depth
    band_bed_w: tuple[int, int]
    p_band_bed: float              # a bedroom in the living band (with >= 2 bedrooms)
    p_corner_kitchen: float
    seed_stream: int               # the last word of the preset's SeedSequence: each preset its own plans
    #: every this many failed candidates, drop a closet or a bedroom (never below the config's minima);
    #: 0 = never
    relax_every: int = 0
    balcony_d: tuple[int, int] = (16, 22)  # the living band's balcony depth
    p_full_balcony: float = 0.4            # the balcony spans the whole band (always in rect mode)
    p_kitchen_column: float = 0.0          # the kitchen is a column room by the entrance, not in the band
    kitchen_col_h: tuple[int, int] = (44, 56)
    p_single_sided: float = 0.0            # one column beside the corridor: a long, narrow footprint
    single_sided_max: int = 0              # ... when the column's rooms add up to at most this many px
    p_studio: float = 0.0                  # one-bedroom plans: the band's main room is the bedroom (1K / 1R)
    #: relative odds of 1, 2, 3 bedrooms (within ProceduralConfig.bedrooms); None: uniform
    bed_odds: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        # a preset is data: an empty range would make `_Draws.between` fail in the middle of a plan
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, tuple) and len(value) == 2 and f.name != "bed_odds" and value[0] > value[1]:
                raise ValueError(f"Proportions.{f.name}: need min <= max, got {value}")


#: Fitted to the R2V room shares (bedroom 32%, living_room incl. corridors 18%, kitchen 13% of the footprint):
#: larger bedrooms and kitchens, a narrow corridor, a shallow living band; two columns where the rooms need
#: them.
CORRIDOR = Proportions(bed_h=(60, 80), col_w=(58, 76), corridor_w=(18, 22), band_d=(42, 54),
                       kitchen_w=(54, 68), kitchen_d=(40, 50), band_bed_w=(60, 72), p_band_bed=0.6,
                       p_corner_kitchen=0.2, seed_stream=3, relax_every=12)
#: The corridor proportions with the structure of the Japanese (LIFULL) apartments that R2V holds: elongated
#: footprints (a single column beside the corridor), the kitchen by the entrance, one-room plans whose main
#: room is the bedroom, bedroom counts weighted towards one, deeper full-width balconies.
LIFULL = replace(CORRIDOR, seed_stream=4, balcony_d=(18, 26), p_full_balcony=0.6, p_kitchen_column=0.6,
                 kitchen_col_h=(44, 56), p_single_sided=0.9, single_sided_max=240, p_studio=0.5,
                 bed_odds=(0.5, 0.33, 0.17))
#: Selectable presets (ProceduralConfig.preset), the default first.
PRESETS: dict[str, Proportions] = {"lifull": LIFULL, "corridor": CORRIDOR}
DEFAULT_PRESET = "lifull"


@dataclass(frozen=True)
class ProceduralConfig:
    """Parameters of the generator: the drawing board, the preset, room counts, walls, doors, retries.

    Room counts are inclusive ranges; walls, doors and ``margin`` are px at RPLAN's scale, like the rooms.
    """

    height: int = 256  # the drawing board (>= 256 px a side); the plan's size does not depend on it
    width: int = 256
    preset: str = DEFAULT_PRESET
    bedrooms: tuple[int, int] = (1, 3)
    #: rooms of the wet core: 1 unit bath, 2 washroom + bath, 3 toilet + washroom + bath
    wet_rooms: tuple[int, int] = (2, 3)
    closets: tuple[int, int] = (1, 4)
    balconies: tuple[int, int] = (0, 2)
    p_rect_footprint: float = 0.2
    exterior_wall: int = 3
    interior_wall: int = 2
    door_width: tuple[int, int] = (12, 16)
    front_door_width: tuple[int, int] = (14, 18)
    #: accepted footprint area / the 256x256 RPLAN canvas; room sizes are rescaled (0.7-1.5x) until it fits
    footprint_fraction: tuple[float, float] = (0.25, 0.45)
    margin: int = 6  # smallest border between the footprint's bounding box and a 256x256 square
    max_attempts: int = 60

    def __post_init__(self) -> None:
        # configs often come back from JSON (manifests, YAML) with lists where ranges are tuples
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, list):
                object.__setattr__(self, f.name, tuple(value))

    def validate(self) -> ProceduralConfig:
        """Raise UserError naming the first invalid field; return self."""
        if min(self.height, self.width) < REFERENCE_SIDE or max(self.height, self.width) > 2048:
            raise UserError(f"ProceduralConfig.height/width: the drawing board must be {REFERENCE_SIDE}-2048 "
                            f"px per side (plans are drawn at RPLAN's scale and fit {REFERENCE_SIDE} px), "
                            f"got {self.height}x{self.width}")
        if self.preset not in PRESETS:
            raise UserError(f"ProceduralConfig.preset: must be one of {', '.join(PRESETS)}, "
                            f"got {self.preset!r}")
        for name, lo_min, hi_max in (("bedrooms", 1, 3), ("wet_rooms", 1, 3), ("closets", 0, 6),
                                     ("balconies", 0, 2)):
            lo, hi = getattr(self, name)
            if not lo_min <= lo <= hi <= hi_max:
                raise UserError(f"ProceduralConfig.{name}: need {lo_min} <= min <= max <= {hi_max}, "
                                f"got ({lo}, {hi})")
        if not 0.0 <= self.p_rect_footprint <= 1.0:
            raise UserError(f"ProceduralConfig.p_rect_footprint: must be a probability in [0, 1], "
                            f"got {self.p_rect_footprint}")
        if not 1 <= self.exterior_wall <= 6:
            raise UserError(f"ProceduralConfig.exterior_wall: must be 1-6 px, got {self.exterior_wall}")
        if not 1 <= self.interior_wall <= 4:
            raise UserError(f"ProceduralConfig.interior_wall: must be 1-4 px, got {self.interior_wall}")
        for name, lo_min, hi_max in (("door_width", 4, 24), ("front_door_width", 4, 28)):
            lo, hi = getattr(self, name)
            if not lo_min <= lo <= hi <= hi_max:
                raise UserError(f"ProceduralConfig.{name}: need {lo_min} <= min <= max <= {hi_max} px, "
                                f"got ({lo}, {hi})")
        lo, hi = self.footprint_fraction
        if not 0.05 <= lo <= hi <= 0.9:
            raise UserError(f"ProceduralConfig.footprint_fraction: need 0.05 <= min <= max <= 0.9, "
                            f"got {self.footprint_fraction}")
        if not 2 <= self.margin <= 64:
            raise UserError(f"ProceduralConfig.margin: must be 2-64 px, got {self.margin}")
        if self.max_attempts < 1:
            raise UserError(f"ProceduralConfig.max_attempts: must be >= 1, got {self.max_attempts}")
        return self

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict) -> ProceduralConfig:
        """Build from a dict (e.g. a manifest's config); an unknown key is a UserError naming it."""
        return build(cls, data, "ProceduralConfig").validate()  # lists become tuples in __post_init__


DEFAULT_CONFIG = ProceduralConfig()


class _Draws:
    """Uniform draws taken from a NumPy Generator in blocks of 256: a plan makes ~100 small random choices,
    and a list pop is much cheaper than a Generator call. Deterministic in the generator's seed."""

    __slots__ = ("_gen", "_buf")

    def __init__(self, gen: np.random.Generator) -> None:
        self._gen = gen
        self._buf: list[float] = []

    def random(self) -> float:
        """A float in [0, 1)."""
        if not self._buf:
            self._buf = self._gen.random(256).tolist()[::-1]
        return self._buf.pop()

    def between(self, lo: int, hi: int) -> int:
        """An int in [lo, hi], both ends included like every range of this module; ``lo``, drawing nothing,
        when ``hi == lo``."""
        if hi < lo:
            raise ValueError(f"between({lo}, {hi}): empty range")
        return lo + int(self.random() * (hi - lo + 1)) if hi > lo else lo


class _Plan:
    """A candidate layout: paint operations, room classes, doors, front door, corridor id."""

    def __init__(self) -> None:
        self.paint: list[tuple[Rect, int]] = []  # painted in order; later rects overwrite earlier ones
        self.cls: dict[int, int] = {}
        self.doors: list[tuple[int, int, Edge]] = []
        self.front: tuple[int, int, int] = (0, 0, 0)  # (row of the top exterior edge, col lo, col hi)
        self.corridor = 0
        self.wet = 1  # wet rooms of the wet core (1 unit bath, 2 washroom + bath, 3 with a toilet)

    def room(self, cls: int, *rects: Rect) -> int:
        inst = len(self.cls) + 1
        self.cls[inst] = cls
        self.paint += [(r, inst) for r in rects]
        return inst

    def door(self, a: int, b: int, edge: Edge) -> None:
        self.doors.append((a, b, edge))


def _column(p: _Plan, rng: _Draws, slots: list[tuple[str, int]], x0: int, x1: int, y0: int, y1: int,
            inner_left: bool, closets: list[int], s: float) -> list[tuple[int, Rect]]:
    """Stack ``slots`` (kind, nominal height) between rows y0-y1 in columns x0-x1; return the bedrooms'
    (inst, rect).

    ``inner_left`` tells on which side the corridor is (rooms open onto it through that edge).
    ``closets`` is a one-item counter of closets still to carve into bedrooms.
    """
    sizes = [h for _, h in slots]
    cum = np.round(np.cumsum(sizes) * ((y1 - y0) / sum(sizes))).astype(int)  # heights summing to y1 - y0
    edges = (y0 + np.concatenate([[0], cum])).tolist()
    line = x0 if inner_left else x1
    beds = []
    for (kind, _), r0, r1 in zip(slots, edges[:-1], edges[1:], strict=True):
        cor: Edge = ("v", line, r0, r1)
        if kind == "wet":
            wi = int(round((x1 - x0) * (0.45 + 0.15 * rng.random())))
            ix0, ix1 = (x0, x0 + wi) if inner_left else (x1 - wi, x1)
            ox0, ox1 = (ix1, x1) if inner_left else (x0, ix0)
            if p.wet == 1:
                p.door(p.room(sem.BATHROOM, (r0, x0, r1, x1)), p.corridor, cor)
            elif p.wet == 2:
                wash = p.room(sem.BATHROOM, (r0, ix0, r1, ix1))
                p.door(wash, p.corridor, cor)
                bath = p.room(sem.BATHROOM, (r0, ox0, r1, ox1))
                p.door(bath, wash, ("v", ix1 if inner_left else ix0, r0, r1))
            else:  # toilet and washroom on the corridor, the bath behind the toilet opening onto the washroom
                th = int(round((r1 - r0) * (0.4 + 0.1 * rng.random())))
                top_toilet = rng.random() < 0.5
                tr = (r0, r0 + th) if top_toilet else (r1 - th, r1)
                wr = (r0 + th, r1) if top_toilet else (r0, r1 - th)
                toilet = p.room(sem.BATHROOM, (tr[0], ix0, tr[1], ix1))
                p.door(toilet, p.corridor, ("v", line, tr[0], tr[1]))
                wash = p.room(sem.BATHROOM, (wr[0], x0, wr[1], x1))
                p.door(wash, p.corridor, ("v", line, wr[0], wr[1]))
                bath = p.room(sem.BATHROOM, (tr[0], ox0, tr[1], ox1))
                p.door(bath, wash, ("h", tr[1] if top_toilet else tr[0], ox0, ox1))
        elif kind in ("storage", "kitchen"):
            cls = sem.STORAGE if kind == "storage" else sem.KITCHEN
            p.door(p.room(cls, (r0, x0, r1, x1)), p.corridor, cor)
        else:
            bed = p.room(sem.BEDROOM, (r0, x0, r1, x1))
            beds.append((bed, (r0, x0, r1, x1)))
            if kind == "bed":
                p.door(bed, p.corridor, cor)
            if closets[0] > 0 and rng.random() < 0.9:
                closets[0] -= 1
                depth = int(round(rng.between(16, 22) * s))
                ox = (x1 - depth, x1) if inner_left else (x0, x0 + depth)  # against the outer wall
                if rng.random() < 0.55:  # corner closet: the bedroom becomes an L
                    ln = int(round(rng.between(28, 38) * s))
                    top = rng.random() < 0.5
                    rr = (r0, r0 + ln) if top else (r1 - ln, r1)
                    cl = p.room(sem.STORAGE, (rr[0], ox[0], rr[1], ox[1]))
                    if rng.random() < 0.5:
                        p.door(cl, bed, ("v", ox[0] if inner_left else ox[1], rr[0], rr[1]))
                    else:
                        p.door(cl, bed, ("h", rr[1] if top else rr[0], ox[0], ox[1]))
                else:  # a full-height closet strip along the outer wall
                    cl = p.room(sem.STORAGE, (r0, ox[0], r1, ox[1]))
                    p.door(cl, bed, ("v", ox[0] if inner_left else ox[1], r0, r1))
    return beds


def _layout(rng: _Draws, cfg: ProceduralConfig, counts: Counts, s: float,
            pr: Proportions) -> _Plan | None:
    """Draw one candidate in the canonical frame (front door on top, living band at the bottom).

    ``s`` multiplies every room size (the caller adapts it to ``footprint_fraction``).
    """
    n_bed, n_wet, n_clo, n_balc = counts
    p = _Plan()
    p.wet = n_wet
    rect_mode = rng.random() < cfg.p_rect_footprint

    # --- which rooms go beside the corridor, which into the living band
    band_bed = n_bed >= 2 and rng.random() < pr.p_band_bed
    studio = n_bed == 1 and bool(pr.p_studio) and rng.random() < pr.p_studio  # the band room is the bedroom
    kitchen_col = bool(pr.p_kitchen_column) and rng.random() < pr.p_kitchen_column
    slots: list[tuple[str, int]] = [("bed", int(round(rng.between(*pr.bed_h) * s)))
                                    for _ in range(n_bed - band_bed - studio)]
    wet_h = {1: (28, 36), 2: (32, 40), 3: (48, 60)}[n_wet]
    slots.append(("wet", int(round(rng.between(*wet_h) * s))))
    closets = [n_clo]
    if closets[0] and rng.random() < 0.5:
        slots.append(("storage", int(round(rng.between(18, 24) * s))))
        closets[0] -= 1
    order = [slots.pop()] if slots[-1][0] == "storage" else []
    if kitchen_col:  # by the entrance, after the entrance closet
        order.append(("kitchen", int(round(rng.between(*pr.kitchen_col_h) * s))))
    rest = [slots[i] for i in np.argsort([rng.random() for _ in slots])]
    two_sided = len(order) + len(rest) > 2 or rng.random() < 0.7
    if (two_sided and not band_bed and pr.p_single_sided
            and sum(h for _, h in order + rest) <= pr.single_sided_max * s
            and rng.random() < pr.p_single_sided):  # (a band bedroom leaves no living room in a narrow band)
        two_sided = False
    left: list[tuple[str, int]] = []
    right: list[tuple[str, int]] = []
    for sl in order + rest:  # the entrance closet first (top), the rest balanced by height
        if not two_sided or sum(h for _, h in left) <= sum(h for _, h in right):
            left.append(sl)
        else:
            right.append(sl)
    wl = int(round(rng.between(*pr.col_w) * s))
    wr = int(round(rng.between(*pr.col_w) * s)) if right else 0
    cw = max(int(round(rng.between(*pr.corridor_w) * s)), cfg.front_door_width[0] + 6)
    depth = max(sum(h for _, h in left), sum(h for _, h in right))
    if not right and rng.random() < 0.5:  # single-sided: corridor on the left or the right
        left, right, wl, wr = right, left, wr, wl
    xc0, xc1 = wl, wl + cw
    width = xc1 + wr

    # --- outline variants (none in rect mode)
    alcove = off_l = off_r = ext_l = ext_r = 0
    if not rect_mode:
        picks = [rng.random() < 0.4 for _ in range(3)]
        if not any(picks):
            picks[rng.between(0, 2)] = True
        if picks[0] and left and right:
            alcove = int(round(rng.between(12, 20) * s))
        if picks[1]:
            off = int(round(rng.between(18, 34) * s))
            shorter = "l" if sum(h for _, h in left) < sum(h for _, h in right) else "r"
            if shorter == "l" and left:
                off_l = off
            elif right:
                off_r = off
        if picks[2]:
            e = int(round(rng.between(18, 44) * s))
            if rng.random() < 0.5:
                ext_l = e
            else:
                ext_r = e
    depth = max(depth, alcove + int(60 * s))

    p.corridor = p.room(sem.LIVING_ROOM, (alcove, xc0, depth, xc1))
    p.front = (alcove, xc0, xc1)
    beds: list[tuple[int, Rect]] = []
    if left:
        beds += _column(p, rng, left, 0, xc0, off_l, depth, False, closets, s)
    if right:
        beds += _column(p, rng, right, xc1, width, off_r, depth, True, closets, s)

    # --- living band: living room, kitchen at an end or in a corner, maybe a bedroom
    band_d = int(round(rng.between(*pr.band_d) * s))
    b0, b1 = depth, depth + band_d
    bx0, bx1 = -ext_l, width + ext_r
    kw = 0 if kitchen_col else int(round(rng.between(*pr.kitchen_w) * s))
    bedw = int(round(rng.between(*pr.band_bed_w) * s)) if band_bed else 0
    kit_left = rng.random() < 0.5
    if kitchen_col and band_bed:  # no kitchen in the band: the band bedroom goes where it fits
        kit_left = bx0 + bedw > xc0 - 2
    # keep the corridor's end over the living room
    if kit_left and bx0 + kw > xc0 - 2:
        kit_left = False
    if not kit_left and bx1 - kw < xc1 + 2:
        kit_left = True
        if bx0 + kw > xc0 - 2:
            return None
    bed_side_free = (bx1 - bedw >= xc1 + 2) if kit_left else (bx0 + bedw <= xc0 - 2)
    if band_bed and (not bed_side_free or bx1 - bx0 - kw - bedw < int(64 * s)):
        return None
    corner_kitchen = rng.random() < pr.p_corner_kitchen
    lx0 = bx0 + (0 if corner_kitchen or not kit_left else kw) + (bedw if not kit_left else 0)
    lx1 = bx1 - (0 if corner_kitchen or kit_left else kw) - (bedw if kit_left else 0)
    living = p.room(sem.BEDROOM if studio else sem.LIVING_ROOM, (b0, lx0, b1, lx1))
    p.door(p.corridor, living, ("h", b0, xc0, xc1))
    kx0, kx1 = (bx0, bx0 + kw) if kit_left else (bx1 - kw, bx1)
    if kitchen_col:  # the kitchen is a column room (placed above); the band holds no kitchen
        pass
    elif corner_kitchen:
        kd = int(round(rng.between(*pr.kitchen_d) * s))
        kitchen = p.room(sem.KITCHEN, (b0, kx0, b0 + kd, kx1))
        p.door(kitchen, living, ("h", b0 + kd, kx0, kx1))
    else:
        kitchen = p.room(sem.KITCHEN, (b0, kx0, b1, kx1))
        p.door(kitchen, living, ("v", kx1 if kit_left else kx0, b0, b1))
    band_bed_inst = 0
    if band_bed:
        ex0, ex1 = (bx1 - bedw, bx1) if kit_left else (bx0, bx0 + bedw)
        band_bed_inst = p.room(sem.BEDROOM, (b0, ex0, b1, ex1))
        p.door(band_bed_inst, living, ("v", ex0 if kit_left else ex1, b0, b1))
        beds.append((band_bed_inst, (b0, ex0, b1, ex1)))
    # a column bedroom right above the living room sometimes opens onto it instead of the corridor
    for inst, (_, c0, r1, c1) in beds:
        if (inst != band_bed_inst and r1 == b0 and min(c1, lx1) - max(c0, lx0) >= int(32 * s)
                and rng.random() < 0.25):
            p.doors = [d for d in p.doors if not (d[0] == inst and d[1] == p.corridor)]
            p.door(inst, living, ("h", b0, max(c0, lx0), min(c1, lx1)))

    # --- balconies: below the living band (full width keeps a rectangle), or beside a column bedroom
    if n_balc:
        bd = int(round(rng.between(*pr.balcony_d) * s))
        full = rect_mode or rng.random() < pr.p_full_balcony
        if full:
            cx0, cx1 = bx0, bx1
        else:
            ln = int(round((lx1 - lx0) * (0.6 + 0.4 * rng.random())))
            cx0 = lx0 + rng.between(0, lx1 - lx0 - ln)
            cx1 = cx0 + ln
        balc = p.room(sem.BALCONY, (b1, cx0, b1 + bd, cx1))
        p.door(balc, living, ("h", b1, max(cx0, lx0), min(cx1, lx1)))
    if n_balc >= 2 and not rect_mode:
        side = [(i, r) for i, r in beds if (r[1] == 0 and ext_l == 0) or (r[3] == width and ext_r == 0)]
        side = [(i, r) for i, r in side if r[2] - r[0] >= int(40 * s) and r[0] >= max(off_l, off_r)]
        if side:
            inst, (r0, c0, r1, c1) = side[int(rng.random() * len(side))]  # uniformly
            bd = int(round(rng.between(14, 20) * s))
            out = (r0, c0 - bd, r1, c0) if c0 == 0 else (r0, c1, r1, c1 + bd)
            balc2 = p.room(sem.BALCONY, out)
            p.door(balc2, inst, ("v", c0 if c0 == 0 else c1, r0, r1))
    return p


def _walls(inst: np.ndarray, t: int) -> np.ndarray:
    """Interior walls: ``t`` px centred on every boundary between two different room instances."""
    a1 = t - t // 2  # the wall spans t // 2 px before the boundary and a1 from it on
    bv = np.zeros(inst.shape, np.uint8)  # bv[r, c]: boundary between rows r-1 and r
    bv[1:] = (inst[1:] != inst[:-1]) & (inst[1:] > 0) & (inst[:-1] > 0)
    bh = np.zeros(inst.shape, np.uint8)
    bh[:, 1:] = (inst[:, 1:] != inst[:, :-1]) & (inst[:, 1:] > 0) & (inst[:, :-1] > 0)
    return (cv2.dilate(bv, np.ones((t, 1), np.uint8), anchor=(0, a1 - 1))
            | cv2.dilate(bh, np.ones((1, t), np.uint8), anchor=(a1 - 1, 0))).astype(bool)


def _door_run(ok: np.ndarray, widths: tuple[int, int], margin: int, rng: _Draws) -> tuple[int, int] | None:
    """(start, width) of a random run of ``ok`` cells keeping ``margin`` cells either side; the width is drawn
    from ``widths`` and narrowed 1 px at a time until a run fits; None when none does."""
    cs = np.concatenate([[0], np.cumsum(ok, dtype=np.int32)])
    for width in range(rng.between(*widths), widths[0] - 1, -1):
        span = width + 2 * margin
        starts = np.nonzero(cs[span:] - cs[:-span] == span)[0]  # both empty when span > ok.size
        if starts.size:
            return int(starts[int(rng.random() * starts.size)]) + margin, width
    return None


def _paint(p: _Plan, rng: _Draws, cfg: ProceduralConfig, board: tuple[int, int],
           offset: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, Rect] | None:
    """Rasterise a candidate: instances, classes, walls, doors, front door; None if a door does not fit."""
    H, W = board
    dr, dc = offset
    inst = np.zeros((H, W), np.int32)
    for (r0, c0, r1, c1), i in p.paint:
        inst[r0 + dr:r1 + dr, c0 + dc:c1 + dc] = i
    lut = np.full(len(p.cls) + 1, sem.OUTSIDE, np.uint8)  # instance -> class
    lut[list(p.cls)] = list(p.cls.values())
    labels = lut[inst]
    k = 2 * cfg.exterior_wall + 1
    foot = (inst > 0).astype(np.uint8)
    wall = foot.astype(bool) & ~cv2.erode(foot, np.ones((k, k), np.uint8), borderType=cv2.BORDER_CONSTANT,
                                          borderValue=0).astype(bool)
    wall |= _walls(inst, cfg.interior_wall)
    labels[wall] = sem.WALL
    inst[wall] = 0
    t = cfg.interior_wall
    a0, a1 = -(t // 2), t - t // 2
    for a, b, (o, line, lo, hi) in p.doors:
        # a vertical edge is a horizontal one of the transposed views (writes go through to labels)
        lab, ins = (labels, inst) if o == "h" else (labels.T, inst.T)
        line, lo, hi = (line + dr, lo + dc, hi + dc) if o == "h" else (line + dc, lo + dr, hi + dr)
        sa, sb = ins[line + a0 - 1, lo:hi], ins[line + a1, lo:hi]
        walled = (lab[line + a0:line + a1, lo:hi] == sem.WALL).all(axis=0)
        ok = (((sa == a) & (sb == b)) | ((sa == b) & (sb == a))) & walled
        run = _door_run(ok, cfg.door_width, 2, rng)
        if run is None:
            return None
        lab[line + a0:line + a1, lo + run[0]:lo + run[0] + run[1]] = sem.DOORWAY
    # front door: through the top exterior wall of the corridor, 1 px clear of its side walls
    row, lo, hi = p.front[0] + dr, p.front[1] + dc, p.front[2] + dc
    e = cfg.exterior_wall
    run = _door_run(inst[row + e, lo:hi] == p.corridor, cfg.front_door_width, 1, rng)
    if run is None or row < 1:
        return None
    pos, fw = run
    labels[row:row + e, lo + pos:lo + pos + fw] = sem.ENTRANCE_DOOR
    return labels, inst, (row, lo + pos, row + e, lo + pos + fw)


def _is_valid(labels: np.ndarray, inst: np.ndarray, p: _Plan, front: Rect) -> bool:
    """Front door next to outside, every traversable cell 4-connected to it, every room big enough."""
    r0, c0, r1, c1 = front
    if not (labels[r0 - 1, c0:c1] == sem.OUTSIDE).all():
        return False
    trav = ((labels <= sem.DOORWAY) | (labels == sem.ENTRANCE_DOOR)).view(np.uint8)
    if cv2.floodFill(trav.copy(), None, (int(c0), int(r0)), 2, flags=4)[0] != int(np.count_nonzero(trav)):
        return False
    area = np.bincount(inst.ravel(), minlength=len(p.cls) + 1)
    return all(area[i] >= (_CORRIDOR_MIN_AREA if i == p.corridor else MIN_ROOM_AREA[c])
               for i, c in p.cls.items())


def _bbox(p: _Plan) -> Rect:
    rs = [r for r, _ in p.paint]
    return min(r[0] for r in rs), min(r[1] for r in rs), max(r[2] for r in rs), max(r[3] for r in rs)


def _relaxed(counts: Counts, cfg: ProceduralConfig, step: int) -> Counts:
    """``counts`` (bedrooms, wet rooms, closets, balconies) with one closet (odd steps) or bedroom (even)
    fewer."""
    n_bed, n_wet, n_clo, n_balc = counts
    if (step % 2 == 1 or n_bed <= cfg.bedrooms[0]) and n_clo > cfg.closets[0]:
        n_clo -= 1
    elif n_bed > cfg.bedrooms[0]:
        n_bed -= 1
    return n_bed, n_wet, n_clo, n_balc


def _weighted_count(rng: _Draws, bounds: tuple[int, int], odds: tuple[float, ...]) -> int:
    """A count in ``bounds`` drawn with ``odds[n - 1]`` for n (counts beyond the odds get the last one)."""
    values = list(range(bounds[0], bounds[1] + 1))
    w = np.array([odds[min(v, len(odds)) - 1] for v in values], float)
    return values[int(np.searchsorted(np.cumsum(w) / w.sum(), rng.random(), side="right"))]


def generate_floorplan(seed: int, config: ProceduralConfig | None = None) -> Floorplan:
    """The plan of ``config.preset`` for ``seed``, centred on the ``height`` x ``width`` board.

    A pure function of (seed, config); each preset draws from its own seed stream, and the board
    changes where the plan lies, never the plan.
    """
    cfg = DEFAULT_CONFIG if config is None else config.validate()
    pr = PRESETS[cfg.preset]
    seq = np.random.SeedSequence([int(seed) & 0xFFFFFFFFFFFF, 0x5E5516, pr.seed_stream])
    rng = _Draws(np.random.default_rng(seq))
    ref, m = REFERENCE_SIDE, cfg.margin
    # room counts are drawn once per seed, so rejected candidates do not bias them towards small plans
    ranges = (cfg.bedrooms, cfg.wet_rooms, cfg.closets, cfg.balconies)
    n_bed, n_wet, n_clo, n_balc = (rng.between(lo, hi) for lo, hi in ranges)
    counts: Counts = (n_bed, n_wet, n_clo, n_balc)
    if pr.bed_odds is not None:  # bedroom counts weighted as in real plans, within the config's range
        counts = (_weighted_count(rng, cfg.bedrooms, pr.bed_odds),) + counts[1:]
    scale = 1.0  # shrinks after too-big candidates, grows after too-small ones
    for attempt in range(cfg.max_attempts):
        if pr.relax_every and attempt and attempt % pr.relax_every == 0:
            counts = _relaxed(counts, cfg, attempt // pr.relax_every)
        k_rot = rng.between(0, 3)
        flip = rng.random() < 0.5
        p = _layout(rng, cfg, counts, scale, pr)
        if p is None:
            continue
        r0, c0, r1, c1 = _bbox(p)
        foot = np.zeros((r1 - r0, c1 - c0), bool)
        for (a, b, c, d), _ in p.paint:
            foot[a - r0:c - r0, b - c0:d - c0] = True
        frac = int(foot.sum()) / (ref * ref)
        if r1 - r0 + 2 * m > ref or c1 - c0 + 2 * m > ref or frac > cfg.footprint_fraction[1]:
            scale = max(0.7, scale * 0.95)
            continue
        if frac < cfg.footprint_fraction[0]:
            scale = min(1.5, scale * 1.05)
            continue
        # two draws that place nothing: removing them would change every later draw, hence every plan
        rng.between(m - r0, ref - m - r1)
        rng.between(m - c0, ref - m - c1)
        board = (cfg.width, cfg.height) if k_rot % 2 else (cfg.height, cfg.width)  # rotated back below
        offset = ((board[0] - r1 - r0) // 2, (board[1] - c1 - c0) // 2)  # the bounding box centred
        painted = _paint(p, rng, cfg, board, offset)
        if painted is None:
            continue
        labels, inst, front = painted
        if not _is_valid(labels, inst, p, front):
            continue
        if k_rot:
            labels, inst = np.rot90(labels, k_rot), np.rot90(inst, k_rot)
        if flip:
            labels, inst = labels[:, ::-1], inst[:, ::-1]
        return Floorplan(labels=np.ascontiguousarray(labels),
                         instances=np.ascontiguousarray(inst, dtype=np.int32),
                         source="procedural", id=f"procedural-{int(seed):06d}",
                         meta={"seed": int(seed), "attempts": attempt + 1,
                               "footprint_fraction": round(frac, 4), "preset": cfg.preset})
    raise UserError(f"ProceduralConfig: no valid {cfg.preset} plan for seed {seed} in {cfg.max_attempts} "
                    "attempts; relax it (wider footprint_fraction, smaller margin, fewer rooms, "
                    "more max_attempts)")
