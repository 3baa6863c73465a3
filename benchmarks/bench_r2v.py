"""R2V conversion: acceptance rate, refusal reasons and speed over a whole annotation folder.

Usage: ``python benchmarks/bench_r2v.py [--r2v-dir DIR] [--naive-plans N]``

Prints (1) accepted / refused files with the missing-door repair on (default) and off, (2) a
histogram of refusal reasons, (3) front-door rules and repairs used, (4) conversion speed in plans/s
(median over a few plans) against a naive baseline that labels each room pixel by a per-pixel Python
point-in-region loop (the loop the vectorised region labelling replaces).
"""

from __future__ import annotations

import argparse
import re
from collections import Counter
from pathlib import Path

import numpy as np
from harness import Table, header, markdown, time_call, time_items

from semsight_bench import semantics as sem
from semsight_bench.errors import UserError
from semsight_bench.floorplans import r2v


def _reason(message: str) -> str:
    """The refusal reason of a one-line error without the file name and per-file details."""
    text = message.split(".txt", 1)[-1].lstrip(":0123456789 ")
    text = re.sub(r"room box\(es\): [^)]*", "room boxes", text)
    text = re.sub(r"\(\d+ disjoint", "(2+ disjoint", text)
    text = re.sub(r"extent \d+ px", "extent N px", text)
    return re.sub(r": [a-z_, ]+$", "", text)


def scan(files: list[Path], root: Path, max_inferred_doors: int) -> tuple[int, Counter, Counter]:
    """(accepted, refusal reasons, front-door rules / repairs) over ``files``."""
    reasons: Counter[str] = Counter()
    rules: Counter[str] = Counter()
    ok = 0
    for f in files:
        try:
            plan = r2v.load_r2v(f, root, max_inferred_doors=max_inferred_doors)
        except UserError as exc:
            reasons[_reason(str(exc))] += 1
            continue
        ok += 1
        rules[f"front door: {plan.meta['front_door_rule']}"] += 1
        rules[f"inferred doors: {plan.meta['inferred_doors']}"] += 1
        if plan.meta["floors"] > 1:
            rules["multi-floor: entrance floor kept"] += 1
    return ok, reasons, rules


def naive_label(canvas_regions: np.ndarray, boxes: np.ndarray, classes: np.ndarray) -> np.ndarray:
    """Baseline: for every pixel, a Python loop finds its region and the nearest box of that region."""
    h, w = canvas_regions.shape
    out = np.full((h, w), 255, np.uint8)
    centres = (boxes[:, :2] + boxes[:, 2:]) / 2
    box_region = [int(canvas_regions[min(max(int(cy), 0), h - 1), min(max(int(cx), 0), w - 1)])
                  for cx, cy in centres]
    for r in range(h):
        for c in range(w):
            rid = canvas_regions[r, c]
            if rid == 0:
                continue
            best, cls = None, sem.LIVING_ROOM
            for k, br in enumerate(box_region):
                if br != rid:
                    continue
                d = (centres[k][0] - c) ** 2 + (centres[k][1] - r) ** 2
                if best is None or d < best:
                    best, cls = d, int(classes[k])
            out[r, c] = cls
    return out


def labelling_inputs(f: Path) -> tuple:
    """(canvas, room boxes, room classes, canvas size) of a plan: what the room labelling step starts from."""
    rows = r2v.parse_r2v(f)
    scale = r2v.door_scale(rows, f)
    offset, size = r2v.plan_transform(rows.walls, scale)
    off4 = np.tile(offset, 2)
    canvas = r2v._rasterise(rows.walls * scale + off4, size)
    return canvas, rows.room_boxes * scale + off4, rows.room_classes, size


def label_vectorised(canvas, boxes: np.ndarray, classes: np.ndarray, size: int) -> np.ndarray:
    """The loader's room labelling step: region of each box, then every region painted at once."""
    region_of = np.array([r2v._box_region(canvas, b, size) for b in boxes], np.int64)
    labels = np.zeros(canvas.regions.shape, np.uint8)
    r2v._label_rooms(canvas, boxes, classes, region_of, labels, np.zeros(labels.shape, np.int32))
    return labels


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--r2v-dir", type=Path, default=Path("data/r2v"),
                    help="R2V plan folder (default data/r2v: `semsight-bench download r2v --out data/r2v`)")
    ap.add_argument("--naive-plans", type=int, default=3)
    args = ap.parse_args(argv)
    root = args.r2v_dir
    files = r2v.list_r2v_files(root)
    n = len(files)
    print(header(f"R2V folder {root}: {n} files"), flush=True)
    settings = {}
    for repair in (r2v.MAX_INFERRED_DOORS, 0):
        settings[repair] = time_call(lambda repair=repair: scan(files, root, repair), repeats=1, warmup=0)
    rows = []
    for repair, timing in settings.items():
        ok = timing.result[0]
        name = f"missing-door repair <= {repair}" if repair else "no missing-door repair"
        rows.append((name, ok, f"{100 * ok / n:.1f}%", f"{n / timing.median:.1f}"))
    print(markdown(("setting", "accepted", "rate", "plans/s"), rows, (False, True, True, True)))
    ok, reasons, rules = settings[r2v.MAX_INFERRED_DOORS].result
    print(f"\nrefusal reasons (default setting, {n - ok} files)")
    for reason, count in reasons.most_common():
        print(f"{count:>6}  {reason}")
    print("\nrules used by accepted plans")
    for rule, count in sorted(rules.items()):
        print(f"{count:>6}  {rule}")

    picked = []
    for f in files:
        try:
            r2v.load_r2v(f, root)
            picked.append(f)
        except UserError:
            pass
        if len(picked) == args.naive_plans:
            break
    inputs = [labelling_inputs(f) for f in picked]
    table = Table(f"conversion speed ({len(picked)} plans)")
    naive = "room labelling step, naive per-pixel Python"
    for name, timing in (
        ("whole load_r2v (parse, rasterise, label, doors)",
         time_items(lambda f: r2v.load_r2v(f, root), picked)),
        ("room labelling step, vectorised", time_items(lambda a: label_vectorised(*a), inputs)),
        (naive, time_items(lambda a: naive_label(a[0].regions, a[1], a[2]), inputs)),
    ):
        table.add_timing(name, timing, rate="plans/s", baseline=naive if "vectorised" in name else None)
    print()
    table.print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
