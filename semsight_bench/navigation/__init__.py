"""Closed-loop navigation to a target room class (DESIGN.md section 9): episodes, policies, metrics, runner.

Light at import: the heavy pieces (torch, Lightning) are imported by the modules that need them.
"""

from semsight_bench.navigation.episodes import (
    EpisodeList,
    NavEpisode,
    load_episodes,
    make_episodes,
    save_episodes,
)
from semsight_bench.navigation.metrics import EpisodeResult, format_table, summary_table
from semsight_bench.navigation.policies import POLICY_NAMES, make_policy, parse_policies

__all__ = [
    "POLICY_NAMES",
    "EpisodeList",
    "EpisodeResult",
    "NavEpisode",
    "format_table",
    "load_episodes",
    "make_episodes",
    "make_policy",
    "parse_policies",
    "save_episodes",
    "summary_table",
]
