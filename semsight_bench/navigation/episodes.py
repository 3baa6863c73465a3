"""Seeded navigation episode lists: (layout, start cell, target class q), the same for every policy.

An episode is valid when q is a room class present in the layout, no q cell is in the explored
mask after the initial sensing at the start, and a q cell is reachable from the start on the
true map (with the robot's clearance) - an unreachable target would only measure the map, not a
policy. Episode k draws from ``rng_for(seed, "nav-episode", k)``: its layout is
``order[k % L]`` of a seeded permutation of the L layouts (so episodes spread evenly over
layouts), its start a uniform cell of the clearance-eroded traversable mask, its target uniform
over the eligible classes; a start with no eligible class is redrawn (up to ``max_tries``).

Placement: in the robot frame every episode has its own placement, its start at the canvas centre:
``offset`` is the translation from the stored layout to the episode's canvas, and ``start`` is given in
the episode's canvas (the centre). In the centred frame the stored placement is kept (offset 0).

Lists are saved as JSON with the sim config, the seed and the layout ids, and validated on load
(and against the plans they are used with).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from semsight_bench import semantics as sem
from semsight_bench.dataset.format import read_json_file
from semsight_bench.errors import UserError
from semsight_bench.floorplans.frame import FrameConfig, episode_offset, shift
from semsight_bench.navigation import world
from semsight_bench.navigation.config import NavigationConfig
from semsight_bench.seeding import rng_for
from semsight_bench.sim import SimConfig

_DEFAULTS = NavigationConfig()  # the step budget's default is the config's

EPISODES_FORMAT = "semsight-nav-episodes"
EPISODES_VERSION = 2


@dataclass(frozen=True)
class NavEpisode:
    """One navigation task. ``start`` is a (row, col) cell of the episode's canvas (the stored layout moved by
    ``offset``); ``shortest_path_px`` is l_i on the true map."""

    index: int
    layout_index: int
    layout_id: str
    start: tuple[int, int]
    target: int
    shortest_path_px: float
    offset: tuple[int, int] = (0, 0)

    def plan(self, plans: Sequence):
        """This episode's plan: its layout moved by ``offset``."""
        return shift(plans[self.layout_index], self.offset)

    def to_json(self) -> dict[str, Any]:
        return {"index": self.index, "layout_index": self.layout_index, "layout_id": self.layout_id,
                "start": [int(self.start[0]), int(self.start[1])], "target": self.target,
                "target_name": sem.CLASS_NAMES[self.target], "shortest_path_px": self.shortest_path_px,
                "offset": [int(self.offset[0]), int(self.offset[1])]}


@dataclass
class EpisodeList:
    """Episodes plus everything needed to reproduce and check them."""

    episodes: list[NavEpisode]
    seed: int
    sim: dict[str, Any]
    max_steps: int
    layout_ids: list[str]
    source: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.episodes)

    def to_json(self) -> dict[str, Any]:
        return {"format": EPISODES_FORMAT, "version": EPISODES_VERSION, "seed": self.seed,
                "max_steps": self.max_steps, "sim": self.sim, "source": self.source,
                "layout_ids": list(self.layout_ids), "episodes": [e.to_json() for e in self.episodes]}

    @classmethod
    def from_json(cls, raw: Any, where: str = "episode list") -> EpisodeList:
        """Parse and validate a `to_json` dict; `UserError` naming ``where`` and the field on any problem."""
        if not isinstance(raw, dict):
            raise UserError(f"{where}: top level must be an object")
        if raw.get("format") != EPISODES_FORMAT:
            raise UserError(f"{where}: field 'format' is {raw.get('format')!r}, expected {EPISODES_FORMAT!r}")
        if raw.get("version") != EPISODES_VERSION:
            raise UserError(
                f"{where}: field 'version' is {raw.get('version')!r}, expected {EPISODES_VERSION}")
        for key, kind in (("seed", int), ("max_steps", int), ("sim", dict), ("layout_ids", list),
                          ("episodes", list)):
            if not isinstance(raw.get(key), kind) or isinstance(raw.get(key), bool):
                raise UserError(f"{where}: field '{key}' missing or not a {kind.__name__}")
        if raw["max_steps"] < 1:
            raise UserError(f"{where}: field 'max_steps' must be >= 1, got {raw['max_steps']}")
        try:
            SimConfig.from_dict(raw["sim"])
        except UserError as exc:
            raise UserError(f"{where}: field 'sim': {exc}") from exc
        layout_ids = [str(x) for x in raw["layout_ids"]]
        episodes = []
        for i, e in enumerate(raw["episodes"]):
            at = f"{where}: episodes[{i}]"
            if not isinstance(e, dict):
                raise UserError(f"{at} must be an object")
            try:
                start = e["start"]
                offset = e["offset"]
                ep = NavEpisode(index=int(e["index"]), layout_index=int(e["layout_index"]),
                                layout_id=str(e["layout_id"]), start=(int(start[0]), int(start[1])),
                                target=int(e["target"]), shortest_path_px=float(e["shortest_path_px"]),
                                offset=(int(offset[0]), int(offset[1])))
            except (KeyError, TypeError, ValueError, IndexError) as exc:
                raise UserError(f"{at}: missing or malformed field ({type(exc).__name__}: {exc})") from exc
            if ep.index != i:
                raise UserError(f"{at}: field 'index' is {ep.index}, expected {i}")
            if ep.target not in sem.ROOM_CLASSES:
                raise UserError(f"{at}: field 'target' is {ep.target}, expected a room class 0-5")
            if not 0 <= ep.layout_index < len(layout_ids) or layout_ids[ep.layout_index] != ep.layout_id:
                raise UserError(f"{at}: layout_index {ep.layout_index} / layout_id {ep.layout_id!r} do not "
                                "match 'layout_ids'")
            if not np.isfinite(ep.shortest_path_px) or ep.shortest_path_px < 0:
                raise UserError(f"{at}: field 'shortest_path_px' must be a finite number >= 0")
            episodes.append(ep)
        return cls(episodes, int(raw["seed"]), dict(raw["sim"]), int(raw["max_steps"]), layout_ids,
                   dict(raw.get("source") or {}))

    def check_plans(self, plans: Sequence, where: str = "episode list") -> None:
        """Check that ``plans`` are this list's layouts (ids, starts traversable, targets present)."""
        if len(plans) != len(self.layout_ids):
            raise UserError(f"{where}: made for {len(self.layout_ids)} layouts, got {len(plans)}")
        for i, (plan, lid) in enumerate(zip(plans, self.layout_ids, strict=True)):
            if plan.id != lid:
                raise UserError(f"{where}: layout {i} is {plan.id!r}, the list expects {lid!r}")
        for e in self.episodes:
            try:
                labels = e.plan(plans).labels
            except ValueError as exc:
                raise UserError(f"{where}: episodes[{e.index}] offset {e.offset} does not fit {e.layout_id}: "
                                f"{exc}") from exc
            r, c = e.start
            if not (0 <= r < labels.shape[0] and 0 <= c < labels.shape[1]) \
                    or not sem.traversable_mask(labels[r, c]):
                raise UserError(f"{where}: episodes[{e.index}] start {e.start} is not a traversable cell of "
                                f"{e.layout_id}")
            if not (labels == e.target).any():
                raise UserError(f"{where}: episodes[{e.index}] target {sem.CLASS_NAMES[e.target]} is absent "
                                f"from {e.layout_id}")


def load_episodes(path: str | Path) -> EpisodeList:
    """Read and validate an episode list (`EpisodeList.to_json` as JSON, or a result JSON's ``episodes``)."""
    path = Path(path)
    raw = read_json_file(path, "episode list not found", UserError)
    if isinstance(raw, dict) and raw.get("format") != EPISODES_FORMAT \
            and isinstance(raw.get("episodes"), dict):
        raw = raw["episodes"]  # a navigation result file embeds its episode list
    return EpisodeList.from_json(raw, str(path))


def eligible_targets(labels: np.ndarray, seen: np.ndarray) -> list[int]:
    """Room classes present in ``labels`` with no cell inside the ``seen`` mask."""
    present = np.bincount(labels.ravel(), minlength=sem.NUM_CLASSES) > 0
    visible = np.bincount(labels[seen], minlength=sem.NUM_CLASSES) > 0
    return [c for c in sem.ROOM_CLASSES if present[c] and not visible[c]]


def make_episodes(plans: Sequence, num_episodes: int, seed: int, sim_config,
                  max_steps: int = _DEFAULTS.max_steps, source: dict[str, Any] | None = None,
                  max_tries: int = 50, frame: FrameConfig | None = None) -> EpisodeList:
    """Draw ``num_episodes`` valid episodes over ``plans`` (see the module docstring for the rule); ``frame``
    (the dataset's; None: centred, the stored placement kept) places each episode."""
    if num_episodes < 1:
        raise UserError(f"episodes: must be >= 1, got {num_episodes}")
    if not plans:
        raise UserError("episodes: no layouts to draw episodes from")
    order = rng_for(seed, "nav-layout-order").permutation(len(plans))
    episodes: list[NavEpisode] = []
    cache: dict[int, world.PlanMaps] = {}
    k = 0
    failures = 0
    while len(episodes) < num_episodes:
        rng = rng_for(seed, "nav-episode", k)
        li = int(order[k % len(plans)])
        k += 1
        if li not in cache:
            cache[li] = world.PlanMaps.build(plans[li].labels, sim_config)
        maps = cache[li]
        episode = None
        for _ in range(max_tries):
            cells = maps.start_cells
            if len(cells) == 0:
                break
            r, c = (int(v) for v in cells[rng.integers(len(cells))])
            seen = world.initial_view(plans[li].labels, (r, c), sim_config)
            classes = eligible_targets(plans[li].labels, seen)
            dist = {q: maps.distance_to_class(q, (r, c)) for q in classes}
            classes = [q for q in classes if np.isfinite(dist[q])]
            if classes:
                q = int(classes[rng.integers(len(classes))])
                offset = episode_offset((r, c), frame) if frame is not None else (0, 0)
                start = (r + offset[0], c + offset[1])
                episode = NavEpisode(len(episodes), li, plans[li].id, start, q, float(dist[q]), offset)
                break
        if episode is None:
            failures += 1
            if failures > 10 * len(plans) + num_episodes:
                raise UserError(f"episodes: could only draw {len(episodes)} of {num_episodes} valid episodes "
                                f"from {len(plans)} layouts")
            continue
        episodes.append(episode)
    return EpisodeList(episodes=episodes, seed=int(seed), sim=sim_config.to_dict(), max_steps=int(max_steps),
                       layout_ids=[p.id for p in plans], source=dict(source or {}))
