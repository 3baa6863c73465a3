"""The tables of docs/results*.md, regenerated from the small result files committed under docs/runs/.

``collect`` copies what a benchmark output folder holds of each run (result.json and its cross-source
rows cross-<dataset>.json, with their paths made relative to the folder, the training log metrics.csv)
and the summaries of its navigation JSONs (not the per-episode records) into a folder under docs/runs/;
``table`` prints the prediction table of such a folder (every run's metrics on one split, in %, with the
layout-bootstrap 95% CI of the headline) and, when there are navigation summaries, the navigation table.
Every number in the docs' result tables is printed by this script from a committed file, so a reader can
check it and a rerun can refresh it.

    python benchmarks/results_tables.py collect OUT docs/runs/NAME
    python benchmarks/results_tables.py nav RESULT.json... --dest docs/runs/NAME
    python benchmarks/results_tables.py table docs/runs/NAME [--split val|test]
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import sys
from pathlib import Path
from typing import Any

from harness import markdown

#: (column, result.json key without the split prefix, with the CI)
PREDICTION_COLUMNS = (
    ("canvas mIoU", "canvas_miou", True),
    ("F1 bedroom", "canvas_f1_bedroom", False),
    ("F1 living", "canvas_f1_living_room", False),
    ("F1 kitchen", "canvas_f1_kitchen", False),
    ("F1 bathroom", "canvas_f1_bathroom", False),
    ("inside mIoU", "inside_miou", False),
    ("inside PA", "inside_pa", False),
    ("inside PA relaxed (dropped)", "inside_pa_relaxed", False),
    ("inside P_q AUC", "inside_pq_auc", False),
)


#: An absolute path in free text (results.md, results.csv): a slash-led run of path characters.
_ABSOLUTE = re.compile(r"(?<![\w.:/])/[\w.@+-]+(?:/[\w.@+-]+)*")


def _portable_path(text: str, out: Path | None = None) -> str:
    """An absolute path without the measuring machine's folders: relative to the benchmark output ``out``
    when inside it, else from its first ``runs/`` component on, else its last component."""
    if out is not None and (text == str(out) or text.startswith(str(out) + "/")):
        return text[len(str(out)) + 1:] or "."
    return text[text.index("/runs/") + 1:] if "/runs/" in text else Path(text).name


def _portable(value: Any, out: Path | None = None) -> Any:
    """``value`` (a JSON value, recursively) with every absolute path made portable (`_portable_path`)."""
    if isinstance(value, dict):
        return {k: _portable(v, out) for k, v in value.items()}
    if isinstance(value, list):
        return [_portable(v, out) for v in value]
    if isinstance(value, str) and value.startswith("/"):
        return _portable_path(value, out)
    return value


def collect(out: Path, dest: Path) -> int:
    """Copy the small result files of benchmark output ``out`` into ``dest``; return how many runs."""
    out = out.resolve()
    runs = sorted((out / "runs").glob("*/result.json"))
    if not runs:
        raise SystemExit(f"{out}/runs: no result.json found")
    dest.mkdir(parents=True, exist_ok=True)
    for path in runs:
        for scored in (path, *sorted(path.parent.glob("cross-*.json"))):  # its own split, then cross-source
            result = _portable(json.loads(scored.read_text()), out)
            suffix = "" if scored == path else "." + scored.stem
            (dest / f"{path.parent.name}{suffix}.json").write_text(json.dumps(result, indent=1) + "\n")
        log = path.parent / "logs" / "metrics.csv"
        if log.is_file():
            shutil.copyfile(log, dest / f"{path.parent.name}.metrics.csv")
    navs = sorted((out / "navigation").glob("*.json")) if (out / "navigation").is_dir() else []
    collect_navigation([n for n in navs if not n.name.endswith(".key.json")], dest)
    for name in ("results.csv", "results.md"):
        if (out / name).is_file():
            text = _ABSOLUTE.sub(lambda m: _portable_path(m.group(0), out), (out / name).read_text())
            (dest / name).write_text(text)
    return len(runs)


def collect_navigation(files: list[Path], dest: Path) -> None:
    """Keep the summary, config and episode-list header of navigation result JSONs (not the per-episode
    records) as ``dest/navigation-<stem>.json``."""
    dest.mkdir(parents=True, exist_ok=True)
    for nav in files:
        raw = json.loads(nav.read_text())
        header = {k: v for k, v in (raw.get("episodes") or {}).items() if k != "episodes"}
        keep = _portable({"summary": raw.get("summary"), "config": raw.get("config"), "episodes": header})
        (dest / f"navigation-{nav.stem}.json").write_text(json.dumps(keep, indent=1, default=str) + "\n")


def _pct(result: dict[str, Any], key: str) -> float | None:
    value = result.get(key)
    return None if value is None else 100.0 * float(value)


def prediction_rows(folder: Path, split: str) -> list[list[str]]:
    """One row per run of ``folder``: the PREDICTION_COLUMNS on ``split`` (val or test); a name trained with
    several seeds in the folder carries its seed."""
    prefix = "val_" if split == "val" else ""
    paths = sorted(folder.glob("*.json"), key=lambda p: (p.name.split(".")[0], ".cross-" in p.name))
    results = [json.loads(p.read_text()) for p in paths if not p.name.startswith("navigation-")]
    results = [r for r in results if f"{prefix}canvas_miou" in r]
    seeds: dict[str, set[int]] = {}
    for result in results:
        seeds.setdefault(str(result["name"]), set()).add(int(result.get("seed") or 0))
    rows = []
    for result in results:
        name = str(result["name"])
        label = name + (f", seed {result.get('seed') or 0}" if len(seeds[name]) > 1 else "")
        cells = [label, f"{result.get('train_seconds') or 0:.0f}"]
        for _, key, with_ci in PREDICTION_COLUMNS:
            value = _pct(result, prefix + key)
            text = "-" if value is None else f"{value:.1f}"
            if with_ci and value is not None and f"{prefix}{key}_ci_low" in result:
                text += (f" [{_pct(result, f'{prefix}{key}_ci_low'):.1f}, "
                         f"{_pct(result, f'{prefix}{key}_ci_high'):.1f}]")
            if key == "inside_pa_relaxed" and value is not None:
                text += f" ({_pct(result, prefix + 'inside_relaxed_dropped'):.1f})"
            cells.append(text)
        rows.append(cells)
    return rows


def _ci(d: dict[str, Any] | None, scale: float = 1.0) -> str:
    if not d:
        return "-"
    low, high = d.get("low"), d.get("high")
    return f"{d['mean'] * scale:.1f}" + ("" if low is None else f" [{low * scale:.1f}, {high * scale:.1f}]")


NAV_HEADER = ["job", "split", "policy", "Steps", "paired vs frontier", "SPL %", "steps to reach"]
NAV_RIGHT = [False, False, False, True, True, True, True]  # right-aligned columns


def navigation_rows(folder: Path) -> list[list[str]]:
    """One row per (job, policy) of the navigation summaries in ``folder``, with its episodes' split."""
    rows = []
    for path in sorted(folder.glob("navigation-*.json")):
        record = json.loads(path.read_text())
        summary, split = record["summary"], record.get("config", {}).get("split", "-")
        paired = summary.get("paired_vs_frontier", {})
        for policy, s in summary["policies"].items():
            overall = s["overall"]
            diff = (paired.get(policy) or {}).get("steps_difference")
            rows.append([path.stem.removeprefix("navigation-"), split, policy, _ci(overall.get("steps")),
                         _ci(diff), _ci(overall.get("spl"), 100.0), _ci(overall.get("steps_to_reach"))])
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    c = sub.add_parser("collect", help="copy a benchmark output's small result files into a docs folder")
    c.add_argument("out", type=Path)
    c.add_argument("dest", type=Path)
    n = sub.add_parser("nav", help="keep the summaries of `navigate` result JSONs in a docs folder")
    n.add_argument("files", type=Path, nargs="+")
    n.add_argument("--dest", type=Path, required=True)
    t = sub.add_parser("table", help="print the tables of a collected folder")
    t.add_argument("folder", type=Path)
    t.add_argument("--split", default="test", choices=("val", "test"))
    args = ap.parse_args(argv)
    if args.command == "collect":
        print(f"{collect(args.out, args.dest)} runs -> {args.dest}")
        return 0
    if args.command == "nav":
        collect_navigation(args.files, args.dest)
        print(f"{len(args.files)} navigation summaries -> {args.dest}")
        return 0
    rows = prediction_rows(args.folder, args.split)
    nav = navigation_rows(args.folder)
    if not rows and nav:
        print("navigation (mean [95% CI by bootstrap over layouts])\n")
        print(markdown(NAV_HEADER, nav, NAV_RIGHT))
        return 0
    if not rows:
        print(f"{args.folder}: no run scored on {args.split}", file=sys.stderr)
        return 1
    print(f"{args.split} split, % (95% CI by bootstrap over layouts)\n")
    print(markdown(["run", "train s", *[c for c, _, _ in PREDICTION_COLUMNS]], rows,
                   [False] + [True] * (len(PREDICTION_COLUMNS) + 1)))
    if nav:
        print("\nnavigation (mean [95% CI by bootstrap over layouts])\n")
        print(markdown(NAV_HEADER, nav, NAV_RIGHT))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
