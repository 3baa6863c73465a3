"""Replaying the sensor along a stored path gives the simulator's explored mask at every recorded step."""

from __future__ import annotations

import numpy as np
import pytest

from semsight_bench.errors import UserError
from semsight_bench.floorplans.procedural import generate_floorplan
from semsight_bench.sim import SimConfig
from semsight_bench.sim.explorer import run_exploration
from semsight_bench.sim.replay import ExploredReplay


@pytest.mark.parametrize("seed, range_px", [(0, 64.0), (5, 40.0), (11, 24.0)])
def test_replay_matches_recorded_frames_exactly(seed, range_px):
    plan = generate_floorplan(seed)
    sim = SimConfig(range_px=range_px, max_steps=60, frame_every=5, num_frames=12)
    episode = run_exploration(plan, sim, seed=seed)
    replay = ExploredReplay(sim)
    for k, step in enumerate(episode.frame_steps):
        assert np.array_equal(replay.explored_at(plan.labels, episode.path, int(step)), episode.explored[k])
    early = replay.explored_at(plan.labels, episode.path, 0)
    assert early.any() and early.sum() < episode.explored[0].sum()  # step 0 sees less than step 5


def test_replay_refuses_a_random_sensor_and_bad_steps():
    with pytest.raises(UserError, match="sensor_drop"):
        ExploredReplay(SimConfig(sensor_drop=0.1))
    plan = generate_floorplan(1)
    sim = SimConfig(max_steps=10, frame_every=5, num_frames=2)
    episode = run_exploration(plan, sim, seed=1)
    with pytest.raises(ValueError, match="outside the path"):
        ExploredReplay(sim).explored_at(plan.labels, episode.path, 11)
