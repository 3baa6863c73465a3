"""The navigation result file: episode list, per-episode records, summary and run config, as one JSON.

``{"format": "semsight-nav-results", "version": 2 (protocol v2 metrics), "config": {...},
"episodes": <episode list>, "records": [EpisodeResult...], "summary": <metrics.summary_table>}``.
Written atomically; read back with validation so that a result file can be re-summarised or
compared without the code that produced it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from semsight_bench.dataset.format import atomic_write_bytes, read_json_file
from semsight_bench.errors import UserError
from semsight_bench.navigation.episodes import EpisodeList
from semsight_bench.navigation.metrics import EpisodeResult, summary_table

RESULTS_FORMAT = "semsight-nav-results"
RESULTS_VERSION = 2


@dataclass
class NavResults:
    """Everything one `navigate` run produced."""

    episodes: EpisodeList
    records: list[EpisodeResult]
    config: dict[str, Any]
    traces: dict[str, dict[int, Any]] = field(default_factory=dict, repr=False, compare=False)  # not written
    stats: Any = field(default=None, repr=False, compare=False)  # runner.RunStats, not written

    @property
    def summary(self) -> dict[str, Any]:
        """`summary_table` of the records, intervals by bootstrap over the episode list's layouts."""
        layout_of = {e.index: e.layout_index for e in self.episodes.episodes}
        return summary_table(self.records, layout_of=layout_of)

    def to_json(self) -> dict[str, Any]:
        return {"format": RESULTS_FORMAT, "version": RESULTS_VERSION, "config": self.config,
                "episodes": self.episodes.to_json(), "records": [r.to_json() for r in self.records],
                "summary": self.summary}


def write_results(path: str | Path, results: NavResults) -> Path:
    """Write the result JSON atomically (an existing file is replaced only once the new one is complete)."""
    path = Path(path)
    atomic_write_bytes(path, (json.dumps(results.to_json(), indent=1) + "\n").encode())
    return path


def read_results(path: str | Path) -> NavResults:
    """Read and validate a result JSON written by `write_results`."""
    path = Path(path)
    raw = read_json_file(path, "result file not found", UserError)
    if not isinstance(raw, dict) or raw.get("format") != RESULTS_FORMAT:
        raise UserError(f"{path}: field 'format' is not {RESULTS_FORMAT!r}")
    if raw.get("version") != RESULTS_VERSION:
        raise UserError(f"{path}: field 'version' is {raw.get('version')!r}, expected {RESULTS_VERSION} "
                        "(navigation protocol v2: rerun navigate)")
    episodes = EpisodeList.from_json(raw.get("episodes"), f"{path}: episodes")
    if not isinstance(raw.get("records"), list):
        raise UserError(f"{path}: field 'records' missing or not a list")
    records = []
    for i, r in enumerate(raw["records"]):
        try:
            rec = EpisodeResult.from_json(r)
        except (KeyError, TypeError) as exc:
            raise UserError(f"{path}: records[{i}] malformed ({type(exc).__name__}: {exc})") from exc
        if not 0 <= rec.episode < len(episodes):
            raise UserError(
                f"{path}: records[{i}].episode {rec.episode} outside the {len(episodes)} episodes")
        records.append(rec)
    return NavResults(episodes, records, dict(raw.get("config") or {}))
