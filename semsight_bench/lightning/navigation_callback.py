"""`NavigationEvalCallback`: closed-loop navigation with the model being trained, logged beside pixel metrics.

After every ``every_n``-th validation run (sanity checks skipped) it runs a small fixed episode
list with the `semsight` policy steered by the LightningModule itself and logs the protocol-v2
means ``nav/steps`` (to discovery), ``nav/steps_to_reach``, ``nav/success``, ``nav/spl``,
``nav/exploration_ratio``, ``nav/exploration_ratio_canvas``; the frontier baseline on the same
episodes is computed once, cached, and logged as ``nav/frontier_steps`` etc., plus the paired
mean differences ``nav/steps_vs_frontier`` and ``nav/steps_to_reach_vs_frontier``. ``nav/steps``
and ``nav/steps_vs_frontier`` also go to the progress bar. Policy parameters come from
``navigation`` (a `NavigationConfig` or its dict; the callback's own ``episodes``/``max_steps``
keep the run small; ``seed`` None takes the config's). Episodes come from the val split of the
datamodule's ``data_dir`` (or ``data_dir`` given here); without one, from procedural plans of
seeds ``procedural_seed + i`` (disjoint from the generator's default seeds 0..N).
Every rank computes the same deterministic numbers, so logging needs no synchronisation.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from lightning.pytorch import Callback, LightningModule, Trainer

from semsight_bench.floorplans.frame import FrameConfig, frame_of, on_canvas
from semsight_bench.floorplans.procedural import ProceduralConfig, generate_floorplan
from semsight_bench.navigation.config import NavigationConfig
from semsight_bench.navigation.data import load_split_plans
from semsight_bench.navigation.episodes import EpisodeList, make_episodes
from semsight_bench.navigation.metrics import EpisodeResult
from semsight_bench.navigation.policies import make_policy
from semsight_bench.navigation.runner import BatchedPredictor, run_policy
from semsight_bench.sim import SimConfig

PROCEDURAL_SEED = 1_000_000
LOGGED = ("steps", "steps_to_reach", "success", "spl", "exploration_ratio", "exploration_ratio_canvas")
PROG_BAR = ("nav/steps", "nav/steps_vs_frontier")


def _means(records: list[EpisodeResult]) -> dict[str, float]:
    """Each logged metric's mean over the episodes (`summarize`'s means, without its bootstrap intervals)."""
    return {k: float(np.asarray([float(getattr(r, k)) for r in records], np.float64).mean()) for k in LOGGED}


class NavigationEvalCallback(Callback):
    """Log navigation metrics of the model under training every ``every_n`` validation runs."""

    def __init__(self, every_n: int = 1, episodes: int = 16, layouts: int = 8, max_steps: int = 200,
                 seed: int | None = None, navigation: NavigationConfig | dict[str, Any] | None = None,
                 batch_size: int = 16, data_dir: str | None = None, procedural: dict[str, Any] | None = None,
                 procedural_seed: int = PROCEDURAL_SEED, sim: dict[str, Any] | None = None) -> None:
        super().__init__()
        if every_n < 1 or episodes < 1 or layouts < 1 or max_steps < 1:
            raise ValueError("NavigationEvalCallback: every_n, episodes, layouts and max_steps must be >= 1")
        self.every_n = int(every_n)
        self.num_episodes = int(episodes)
        self.num_layouts = int(layouts)
        self.max_steps = int(max_steps)
        nav = (navigation if isinstance(navigation, NavigationConfig)
               else NavigationConfig.from_dict(navigation))
        self.seed = nav.seed if seed is None else int(seed)  # None: the navigation config's seed
        self.config = nav.with_(episodes=self.num_episodes, max_steps=self.max_steps, seed=self.seed,
                                pq_source="target" if nav.pq_source == "truth" else nav.pq_source)
        self.batch_size = int(batch_size)
        self.data_dir = data_dir
        self.procedural = procedural
        self.procedural_seed = int(procedural_seed)
        self.sim = sim
        self._runs = 0
        self._plans: list | None = None
        self._episodes: EpisodeList | None = None
        self._sim_config = None
        self._frontier: dict[str, float] | None = None
        self._frontier_records: list[EpisodeResult] | None = None
        self.last: dict[str, float] = {}

    def _prepare(self, trainer: Trainer) -> None:
        if self._episodes is not None:
            return
        dm = getattr(trainer, "datamodule", None)
        data_dir = self.data_dir or getattr(dm, "data_dir", None)
        if data_dir is not None and (Path(data_dir) / "manifest.json").is_file():
            plans, sim_config, manifest = load_split_plans(data_dir, "val", self.num_layouts)
            frame = frame_of(manifest.config, f"{data_dir}/manifest.json")
            source = {"data": str(data_dir), "split": "val"}
        else:
            hp = getattr(dm, "hparams", None) or {}
            proc = self.procedural if self.procedural is not None else hp.get("procedural")
            sim = self.sim if self.sim is not None else hp.get("sim")
            pcfg = ProceduralConfig(**proc) if proc else None
            frame = FrameConfig()
            plans = [on_canvas(generate_floorplan(self.procedural_seed + i, pcfg), frame)
                     for i in range(self.num_layouts)]
            sim_config = SimConfig.from_dict(sim or {})
            source = {"procedural_seed": self.procedural_seed}
        if self.sim is not None and data_dir is not None:
            sim_config = SimConfig.from_dict(self.sim)
        self._plans, self._sim_config = plans, sim_config
        self._episodes = make_episodes(plans, self.num_episodes, self.seed, sim_config, self.max_steps,
                                       source, frame=frame)

    def _policy(self, name: str):
        return make_policy(name, self.config)

    def on_validation_epoch_end(self, trainer: Trainer, pl_module: LightningModule) -> None:
        if trainer.sanity_checking:
            return
        self._runs += 1
        if (self._runs - 1) % self.every_n != 0:
            return
        self._prepare(trainer)
        assert self._episodes is not None and self._plans is not None
        if self._frontier is None:
            recs, _ = run_policy(self._plans, self._episodes, self._policy("frontier"), self._sim_config)
            self._frontier = _means(recs)
            self._frontier_records = recs
        was_training = pl_module.training
        pl_module.eval()
        try:
            recs, _ = run_policy(self._plans, self._episodes, self._policy("semsight"), self._sim_config,
                                 BatchedPredictor(pl_module, self.batch_size, self.config.pq_source,
                                                  self.config.precision))
        finally:
            pl_module.train(was_training)
        nav = _means(recs)
        values = {f"nav/{k}": v for k, v in nav.items()}
        values.update({f"nav/frontier_{k}": v for k, v in self._frontier.items()})
        assert self._frontier_records is not None
        for key in ("steps", "steps_to_reach"):
            values[f"nav/{key}_vs_frontier"] = float(np.mean(np.subtract(
                [getattr(r, key) for r in recs], [getattr(r, key) for r in self._frontier_records])))
        self.last = values
        bar = {k: v for k, v in values.items() if k in PROG_BAR}
        rest = {k: v for k, v in values.items() if k not in PROG_BAR}
        pl_module.log_dict(bar, on_step=False, on_epoch=True, sync_dist=False, prog_bar=True)
        pl_module.log_dict(rest, on_step=False, on_epoch=True, sync_dist=False)
