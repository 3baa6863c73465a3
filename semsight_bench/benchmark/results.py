"""Aggregate benchmark runs into `results.csv` and the tables of `results.md` (mean ± std over seeds).

Run rows carry the flat protocol-v3 keys (``canvas_miou``, ``inside_pa_relaxed``, ..., ``explored_pq_mean``,
the layout-bootstrap bounds ``<key>_ci_low`` / ``<key>_ci_high`` and the whole-validation-split scores
``val_<key>``; see :func:`flat_test_metrics`, :func:`flat_val_metrics`). results.md leads with the
headline: room mIoU and per-room-class F1 over every unexplored pixel (``canvas``), each with its 95% CI;
then the ``inside`` diagnostics (the relaxed PA that is compared with the paper beside the share of pixels
the relaxation drops), inside F1, and the other canvas scores. Every table lists every run, the
non-learned floors (CopyObserved, FrequencyPrior, LayoutPrior) included. results.csv holds every key of
every run.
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
from semsight_bench.metrics.keys import CI_SUFFIXES, flat_metric_name

ROOM_NAMES = tuple(sem.CLASS_NAMES[c] for c in sem.ROOM_CLASSES)

#: A table column: (flat key, header, as percent?, digits, with its 95% CI?).
Column = tuple[str, str, bool, int, bool]

#: Headline table: the canvas region (every unexplored pixel; a room predicted on outside is a false
#: positive).
HEADLINE_COLUMNS: tuple[Column, ...] = (
    ("canvas_miou", "mIoU % [95% CI]", True, 1, True),
    *((f"canvas_f1_{c}", f"F1 {c} % [95% CI]", True, 1, True) for c in ROOM_NAMES),
    ("val_canvas_miou", "val mIoU %", True, 1, False),
)
#: Diagnostics inside the building (unexplored pixels with ground truth != outside).
INSIDE_COLUMNS: tuple[Column, ...] = (
    ("inside_pa", "PA %", True, 1, False),
    ("inside_pa_relaxed", "PA relaxed % [95% CI]", True, 1, True),
    ("inside_relaxed_dropped", "relaxed dropped %", True, 1, False),
    ("inside_miou", "mIoU % [95% CI]", True, 1, True),
    ("inside_fwiou_relaxed", "FWIoU relaxed %", True, 1, False),
    ("inside_sc", "SC %", True, 1, False),
    ("inside_pq_auc", "P_q AUC %", True, 1, False),
    ("inside_pq_ap", "P_q AP %", True, 1, False),
    ("inside_pq_ece", "P_q ECE", False, 3, False),
    ("explored_pq_mean", "explored P_q", False, 3, False),
)
#: Inside F1 per room class.
INSIDE_F1_COLUMNS: tuple[Column, ...] = tuple(
    (f"inside_f1_{c}", f"{c} % [95% CI]", True, 1, True) for c in ROOM_NAMES)
#: The other canvas scores (the version-1 numbers and more).
CANVAS_COLUMNS: tuple[Column, ...] = (
    ("canvas_pa", "PA %", True, 1, True),
    ("canvas_pa_relaxed", "PA relaxed %", True, 1, False),
    ("canvas_relaxed_dropped", "relaxed dropped %", True, 1, False),
    ("canvas_fwiou", "FWIoU %", True, 1, False),
    ("canvas_fwiou_relaxed", "FWIoU relaxed %", True, 1, False),
    ("canvas_sc", "SC %", True, 1, False),
    ("canvas_pq_auc", "P_q AUC %", True, 1, False),
    ("canvas_pq_ece", "ECE", False, 3, False),
    ("canvas_pq_brier", "Brier", False, 3, False),
)
#: How the reports name a split (``val`` -> "validation").
SPLIT_NAMES = {"test": "test", "val": "validation"}
#: The non-learned floors every table keeps, so a learned row is always read against them.
FLOORS = ("CopyObserved", "FrequencyPrior", "LayoutPrior")


def flat_test_metrics(logged: Mapping[str, Any]) -> dict[str, float]:
    """``trainer.test``'s dict -> flat float keys: ``test/inside/pa`` (or ``inside/pa``) -> ``inside_pa``."""
    return {flat_metric_name(str(k).removeprefix("test/")): float(v) for k, v in logged.items()}


def flat_val_metrics(logged: Mapping[str, Any]) -> dict[str, float]:
    """Lightning's ``trainer.validate`` dict -> ``val_``-prefixed flat keys (``val/canvas/miou`` ->
    ``val_canvas_miou``): the whole-validation-split scores beside the test ones."""
    return {"val_" + flat_metric_name(str(k).removeprefix("val/")): float(v) for k, v in logged.items()}


def aggregate(rows: Sequence[Mapping[str, Any]],
              keys: Sequence[str]) -> dict[str, dict[str, tuple[float, float, int]]]:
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
                out[name][k] = (float(vals.mean()), float(vals.std(ddof=1)) if vals.size > 1 else 0.0,
                                int(vals.size))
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


def _ci_cell(stats: Mapping[str, tuple[float, float, int]], key: str, pct: bool, digits: int) -> str:
    """``mean [± std over seeds] [low, high]``: the bounds are the seeds' mean layout-bootstrap bounds."""
    text = _cell(stats.get(key), pct, digits)
    low, high = (stats.get(f"{key}_{s}") for s in CI_SUFFIXES)
    if text == "–" or low is None or high is None:
        return text
    scale = 100.0 if pct else 1.0
    return f"{text} [{low[0] * scale:.{digits}f}, {high[0] * scale:.{digits}f}]"


def markdown_table(header: Sequence[str], body: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines)


def _keys_of(columns: Sequence[Column]) -> list[str]:
    """The flat keys a table reads: each column's key, and its CI bounds where it shows them."""
    out: list[str] = []
    for key, _, _, _, ci in columns:
        out += [key, *(f"{key}_{s}" for s in CI_SUFFIXES)] if ci else [key]
    return out


def _floors_note(rows: Sequence[Mapping[str, Any]]) -> str:
    """Which non-learned floors the tables carry (a learned row is read against them), by class or name."""
    classes = {str(r.get("model", "")).rsplit(".", 1)[-1] for r in rows} | {str(r["name"]) for r in rows}
    present = [f for f in FLOORS if f in classes]
    missing = [f for f in FLOORS if f not in classes]
    parts = [f"The non-learned floors {', '.join(present)} are rows of every table."] if present else []
    return " ".join(parts + ([f"Not in this config: {', '.join(missing)}."] if missing else []))


def _region_table(agg: Mapping[str, Mapping[str, tuple[float, float, int]]], names: Sequence[str],
                  columns: Sequence[Column], extra_time: bool) -> str:
    head = ["predictor", "seeds", *(c[1] for c in columns)] + (["train time s"] if extra_time else [])
    body = []
    for n in names:
        row = [n, str(max((s[2] for s in agg[n].values()), default=0))]  # the seeds of its most-seeded key
        row += [_ci_cell(agg[n], k, pct, d) if ci else _cell(agg[n].get(k), pct=pct, digits=d)
                for k, _, pct, d, ci in columns]
        if extra_time:
            row.append(_cell(agg[n].get("train_seconds"), pct=False, digits=0))
        body.append(row)
    return markdown_table(head, body)


def _val_view(row: Mapping[str, Any]) -> dict[str, Any]:
    """The row with its whole-validation-split scores as its metric keys (``val_x`` -> ``x``)."""
    scores = {k.removeprefix("val_"): v for k, v in row.items() if k.startswith("val_")}
    return {"name": row["name"], "model": row.get("model", ""), "train_seconds": row.get("train_seconds"),
            **scores}


def prediction_tables(rows: Sequence[Mapping[str, Any]], split: str = "test") -> str:
    """Markdown: the canvas headline (mIoU and F1 per room class, 95% CIs), the inside diagnostics, inside F1
    per room class, then the other canvas scores; every table has a row per predictor, floors included.
    ``split="val"`` tables the whole-validation-split scores (a selection run, whose test split is unread)."""
    headline = HEADLINE_COLUMNS
    if split == "val":
        rows = [_val_view(r) for r in rows]
        headline = tuple(c for c in HEADLINE_COLUMNS if not c[0].startswith("val_"))
    where = f"{SPLIT_NAMES[split]} split"
    tables = (headline, INSIDE_COLUMNS, INSIDE_F1_COLUMNS, CANVAS_COLUMNS)
    agg = aggregate(rows, [k for cols in tables for k in _keys_of(cols)] + ["train_seconds"])
    names = list(dict.fromkeys(str(r["name"]) for r in rows))
    val_note = " val mIoU: the whole validation split." if split == "test" else ""
    return "\n".join([
        f"### Headline: every unexplored pixel (canvas), room mIoU and F1 per room class ({where})", "",
        "A room predicted where the ground truth is outside counts as a false positive. [95% CI]: "
        f"bootstrap over {split} layouts (a layout's frames resampled together); with several seeds, ± is "
        f"the std over seeds and the bounds are the seeds' mean bounds.{val_note} " + _floors_note(rows), "",
        _region_table(agg, names, headline, extra_time=True), "",
        f"### Inside the building: unexplored pixels with ground truth != outside (diagnostics, {where})",
        "",
        "PA relaxed is the figure compared with the paper; relaxed dropped is the share of inside pixels the "
        "2 px boundary relaxation leaves out of it.", "",
        _region_table(agg, names, INSIDE_COLUMNS, extra_time=False), "",
        f"### Inside the building: F1 per room class ({where})", "",
        _region_table(agg, names, INSIDE_F1_COLUMNS, extra_time=False), "",
        f"### Whole canvas: the other scores (most unexplored pixels are outside; {where})", "",
        _region_table(agg, names, CANVAS_COLUMNS, extra_time=False), "",
    ])


def navigation_table(summaries: Mapping[str, Mapping[str, Any]], split: str = "test") -> str:
    """Markdown of navigation summaries (navigation protocol 2) of ``split``'s episodes: {policy: {steps:
    {mean, low, high, n}, steps_to_reach, success, spl, exploration_ratio, exploration_ratio_canvas,
    paired_steps}}; Steps (to discovery) first."""
    def iv(d: Mapping[str, Any] | None, pct: bool = False, digits: int = 1) -> str:
        if not d:
            return "–"
        s = 100.0 if pct else 1.0
        if d.get("low") is None:
            return f"{d['mean'] * s:.{digits}f}"
        return f"{d['mean'] * s:.{digits}f} [{d['low'] * s:.{digits}f}, {d['high'] * s:.{digits}f}]"

    head = ["policy", "episodes", "Steps to discovery (95% CI)", "Steps to reach (95% CI)",
            "Success % (95% CI)", "SPL % (95% CI)", "Exploration ratio inside % (95% CI)",
            "Exploration ratio canvas % (95% CI)", "Steps vs frontier, paired (95% CI)",
            "SPL vs frontier, paired (95% CI)"]
    body = [[label, str((s.get("steps") or {}).get("n", "")), iv(s.get("steps")), iv(s.get("steps_to_reach")),
             iv(s.get("success"), pct=True), iv(s.get("spl"), pct=True),
             iv(s.get("exploration_ratio"), pct=True), iv(s.get("exploration_ratio_canvas"), pct=True),
             iv(s.get("paired_steps")), iv(s.get("paired_spl"), pct=True)]
            for label, s in summaries.items()]
    note = ("Steps = the first step at which a target cell is seen (the paper's headline; failures count the "
            "budget); exploration ratios at discovery. 95% CIs of the means and of the paired differences: "
            "bootstrap over layouts (the episodes of a layout resampled together).")
    where = SPLIT_NAMES.get(split, split)
    return "\n".join([f"### Closed-loop navigation ({where} episodes; navigation protocol 2)", "",
                      markdown_table(head, body), "", note, ""])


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
