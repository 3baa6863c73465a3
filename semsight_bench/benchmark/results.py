"""Aggregate benchmark runs into `results.csv` and the tables of `results.md` (mean ± std over seeds).

Run rows carry the flat protocol-v2 keys (``inside_pa``, ``canvas_pa``, ..., ``explored_pq_mean``;
see :func:`flat_test_metrics`). results.md leads with the ``inside`` region (unexplored pixels of the
building, the headline), then its per-room-class F1, then the ``canvas`` (version-1) numbers;
results.csv holds every key of every run.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from semsight_bench import semantics as sem
from semsight_bench.dataset.format import atomic_write_bytes
from semsight_bench.metrics.keys import flat_metric_name

#: Headline table (protocol v2, ``inside`` region): (flat key, column, as percent?, digits).
INSIDE_COLUMNS: tuple[tuple[str, str, bool, int], ...] = (
    ("inside_pa", "PA %", True, 1),
    ("inside_pa_relaxed", "PA relaxed %", True, 1),
    ("inside_miou", "mIoU %", True, 1),
    ("inside_fwiou_relaxed", "FWIoU relaxed %", True, 1),
    ("inside_sc", "SC %", True, 1),
    ("inside_pq_auc", "P_q AUC %", True, 1),
    ("inside_pq_ap", "P_q AP %", True, 1),
    ("inside_pq_ece", "P_q ECE", False, 3),
    ("explored_pq_mean", "explored P_q", False, 3),
)
#: Second table: the ``canvas`` region (every unexplored pixel, the version-1 numbers).
CANVAS_COLUMNS: tuple[tuple[str, str, bool, int], ...] = (
    ("canvas_fwiou", "FWIoU %", True, 1),
    ("canvas_pa", "PA %", True, 1),
    ("canvas_sc", "SC %", True, 1),
    ("canvas_fwiou_relaxed", "FWIoU relaxed %", True, 1),
    ("canvas_pa_relaxed", "PA relaxed %", True, 1),
    ("canvas_miou", "mIoU %", True, 1),
    ("canvas_pq_auc", "P_q AUC %", True, 1),
    ("canvas_pq_ece", "ECE", False, 3),
    ("canvas_pq_brier", "Brier", False, 3),
)
ROOM_NAMES = tuple(sem.CLASS_NAMES[c] for c in sem.ROOM_CLASSES)


def flat_test_metrics(logged: Mapping[str, Any]) -> dict[str, float]:
    """Lightning's ``trainer.test`` dict -> flat result keys: ``test/inside/pa`` -> ``inside_pa``, floats.

    Keys without the ``test/`` prefix are flattened the same way (``inside/pa`` -> ``inside_pa``).
    """
    return {flat_metric_name(str(k).removeprefix("test/")): float(v) for k, v in logged.items()}


def aggregate(rows: Sequence[Mapping[str, Any]], keys: Sequence[str]) -> dict[str, dict[str, tuple[float, float, int]]]:
    """{model name: {key: (mean, std, n)}} over the seeds of each model (std with ddof=1; 0 for one seed)."""
    by_name: dict[str, list[Mapping[str, Any]]] = {}
    for r in rows:
        by_name.setdefault(str(r["name"]), []).append(r)
    out: dict[str, dict[str, tuple[float, float, int]]] = {}
    for name, rs in by_name.items():
        out[name] = {}
        for k in keys:
            vals = np.array([float(r[k]) for r in rs if k in r and r[k] is not None and not _isnan(r[k])])
            if vals.size:
                out[name][k] = (float(vals.mean()), float(vals.std(ddof=1)) if vals.size > 1 else 0.0, int(vals.size))
    return out


def _isnan(v: Any) -> bool:
    try:
        return math.isnan(float(v))
    except (TypeError, ValueError):
        return True


def _cell(stat: tuple[float, float, int] | None, pct: bool = True, digits: int = 1) -> str:
    if stat is None:
        return "–"
    mean, std, n = stat
    scale = 100.0 if pct else 1.0
    text = f"{mean * scale:.{digits}f}"
    return text + (f" ± {std * scale:.{digits}f}" if n > 1 else "")


def markdown_table(header: Sequence[str], body: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines)


def _region_table(agg: Mapping[str, Mapping[str, tuple[float, float, int]]], names: Sequence[str],
                  columns: Sequence[tuple[str, str, bool, int]], extra_time: bool) -> str:
    seeds = {n: max((s[2] for s in agg[n].values()), default=0) for n in names}
    head = ["predictor", "seeds", *(c[1] for c in columns)] + (["train time s"] if extra_time else [])
    body = []
    for n in names:
        row = [n, str(seeds[n]), *(_cell(agg[n].get(k), pct=pct, digits=d) for k, _, pct, d in columns)]
        if extra_time:
            row.append(_cell(agg[n].get("train_seconds"), pct=False, digits=0))
        body.append(row)
    return markdown_table(head, body)


def prediction_tables(rows: Sequence[Mapping[str, Any]]) -> str:
    """Markdown: the inside-region headline, inside F1 per room class, then the canvas (v1) table."""
    f1_keys = [f"inside_f1_{c}" for c in ROOM_NAMES]
    keys = [c[0] for c in INSIDE_COLUMNS + CANVAS_COLUMNS] + f1_keys + ["train_seconds"]
    agg = aggregate(rows, keys)
    names = list(dict.fromkeys(str(r["name"]) for r in rows))
    f1_cols = tuple((k, f"{c} %", True, 1) for k, c in zip(f1_keys, ROOM_NAMES, strict=True))
    return "\n".join([
        "### Inside the building: unexplored pixels with ground truth != outside (test split, headline)", "",
        _region_table(agg, names, INSIDE_COLUMNS, extra_time=True), "",
        "### Inside the building: F1 per room class (test split)", "",
        _region_table(agg, names, f1_cols, extra_time=False), "",
        "### Whole canvas: every unexplored pixel, most of them outside (the protocol-v1 numbers, test split)", "",
        _region_table(agg, names, CANVAS_COLUMNS, extra_time=False), "",
    ])


def navigation_table(summaries: Mapping[str, Mapping[str, Any]]) -> str:
    """Markdown of navigation summaries (protocol v2): {policy: {steps: {mean, low, high, n}, steps_to_reach,
    success, spl, exploration_ratio, exploration_ratio_canvas, paired_steps}}; Steps (to discovery) first."""
    def iv(d: Mapping[str, Any] | None, pct: bool = False, digits: int = 1) -> str:
        if not d:
            return "–"
        s = 100.0 if pct else 1.0
        if d.get("low") is None:
            return f"{d['mean'] * s:.{digits}f}"
        return f"{d['mean'] * s:.{digits}f} [{d['low'] * s:.{digits}f}, {d['high'] * s:.{digits}f}]"

    head = ["policy", "episodes", "Steps to discovery (95% CI)", "Steps to reach (95% CI)", "Success % (95% CI)",
            "SPL % (95% CI)", "Exploration ratio inside % (95% CI)", "Exploration ratio canvas % (95% CI)",
            "Steps vs frontier, paired (95% CI)"]
    body = [[label, str((s.get("steps") or {}).get("n", "")), iv(s.get("steps")), iv(s.get("steps_to_reach")),
             iv(s.get("success"), pct=True), iv(s.get("spl"), pct=True), iv(s.get("exploration_ratio"), pct=True),
             iv(s.get("exploration_ratio_canvas"), pct=True), iv(s.get("paired_steps"))]
            for label, s in summaries.items()]
    note = ("Steps = the first step at which a target cell is seen (the paper's headline; failures count the "
            "budget); exploration ratios at discovery.")
    return "\n".join(["### Closed-loop navigation (protocol v2)", "", markdown_table(head, body), "", note, ""])


def write_csv(path: str | Path, rows: Sequence[Mapping[str, Any]]) -> Path:
    """All per-run rows (one line per model and seed), columns in first-seen order."""
    cols = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols)
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k, "") for k in cols})
    atomic_write_bytes(path, buf.getvalue().encode())
    return Path(path)
