"""Aggregate benchmark runs into `results.csv` and the tables of `results.md` (mean ± std over seeds)."""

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

HEADLINE = ("fwiou", "pa", "sc", "fwiou_relaxed", "pa_relaxed", "ece", "brier")
KEY_CLASSES = ("bedroom", "living_room", "kitchen", "bathroom")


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


def prediction_tables(rows: Sequence[Mapping[str, Any]]) -> str:
    """Markdown: headline unexplored metrics, then per-class P/R/F1, then training time."""
    keys = list(HEADLINE) + [f"{m}_{c}" for c in sem.CLASS_NAMES[:6] for m in ("precision", "recall", "f1")] + ["train_seconds"]
    agg = aggregate(rows, keys)
    names = list(dict.fromkeys(str(r["name"]) for r in rows))
    seeds = {n: max((s[2] for s in agg[n].values()), default=0) for n in names}
    head = ["predictor", "seeds", "FWIoU %", "PA %", "SC %", "FWIoU relaxed %", "PA relaxed %", "ECE", "Brier", "train time s"]
    body = [[n, str(seeds[n]), *(_cell(agg[n].get(k)) for k in HEADLINE[:5]),
             _cell(agg[n].get("ece"), pct=False, digits=3), _cell(agg[n].get("brier"), pct=False, digits=3),
             _cell(agg[n].get("train_seconds"), pct=False, digits=0)] for n in names]
    parts = ["### Unexplored-region prediction (test split)", "", markdown_table(head, body), ""]
    head = ["predictor"] + [f"{c} P/R/F1 %" for c in KEY_CLASSES]
    body = [[n] + [" / ".join(_cell(agg[n].get(f"{m}_{c}"), digits=1) for m in ("precision", "recall", "f1"))
                   for c in KEY_CLASSES] for n in names]
    parts += ["### Per-class precision / recall / F1 on unexplored pixels (test split)", "", markdown_table(head, body), ""]
    return "\n".join(parts)


def navigation_table(summaries: Mapping[str, Mapping[str, Any]]) -> str:
    """Markdown of navigation summaries {policy: {steps: {mean, low, high, n}, success, spl, exploration_ratio, paired_steps}}."""
    def iv(d: Mapping[str, Any] | None, pct: bool = False, digits: int = 1) -> str:
        if not d:
            return "–"
        s = 100.0 if pct else 1.0
        if d.get("low") is None:
            return f"{d['mean'] * s:.{digits}f}"
        return f"{d['mean'] * s:.{digits}f} [{d['low'] * s:.{digits}f}, {d['high'] * s:.{digits}f}]"

    head = ["policy", "episodes", "Steps (95% CI)", "Success % (95% CI)", "SPL (95% CI)", "Exploration ratio (95% CI)",
            "Steps vs frontier, paired (95% CI)"]
    body = [[label, str((s.get("steps") or {}).get("n", "")), iv(s.get("steps")), iv(s.get("success"), pct=True),
             iv(s.get("spl"), digits=3), iv(s.get("exploration_ratio"), digits=3), iv(s.get("paired_steps"))]
            for label, s in summaries.items()]
    return "\n".join(["### Closed-loop navigation", "", markdown_table(head, body), ""])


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
