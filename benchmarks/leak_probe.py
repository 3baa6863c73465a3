"""Leak probe: what the canvas placement alone gives away about the unexplored building.

Usage: python benchmarks/leak_probe.py DIR [--split val|test] [--frames 0-9] [--json OUT] [--no-priors]

On the episode dataset DIR (a `semsight-bench generate` output), over the evaluated frames of each
layout of the split:

1. mirrored-box probe: mean IoU of the observed building's box B_obs with the footprint box, and
   of the hull of B_obs and its mirror through the canvas centre and through the fixed point that
   gains most on the train split; the share of the unexplored inside pixels each box covers;
2. spread over layouts of the footprint's canvas share and of its box centre's offset;
3. FrequencyPrior (per-pixel class frequencies of train) against LayoutPrior (class given what the
   robot has seen), both fitted on the train split's frames: PA and room mIoU on the inside pixels
   (unexplored, not outside) of the split.

Prints a markdown table and, with --json, writes every number. A large gain through a fixed point,
or a FrequencyPrior close to LayoutPrior, means the placement leaks where the building lies.
Bad input (no manifest, an empty split, frames not recorded) prints one line and exits 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from semsight_bench import leak_probe as lp
from semsight_bench.dataset.format import DatasetFormatError
from semsight_bench.encoding import NUM_CHANNELS, encode_input
from semsight_bench.errors import UserError
from semsight_bench.metrics import functional as mf
from semsight_bench.semantics import NUM_CLASSES


def parse_frames(text: str) -> list[int]:
    """Frame indices from ``"0-9"``, ``"0,3,5"`` or a mix (``"0-2,7"``); sorted, distinct, >= 0."""
    frames: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        try:
            if "-" in part:
                lo, hi = (int(v) for v in part.split("-", 1))
                if hi < lo:
                    raise ValueError
                frames.update(range(lo, hi + 1))
            else:
                frames.add(int(part))
        except ValueError:
            raise UserError(f"--frames: {text!r} is not a list of frame indices like 0-9 or 0,3,5") from None
    if not frames or min(frames) < 0:
        raise UserError(f"--frames: {text!r} must name frame indices >= 0")
    return sorted(frames)


def first_argmax(logits: np.ndarray) -> np.ndarray:
    """(B,H,W) uint8 argmax over axis 1 of (B,C,H,W) logits (ties: the lower class), one pass per class.

    The predictors' logits are channel-strided views; a per-class pass reads each plane contiguously
    where a strided argmax is many times slower.
    """
    best = logits[:, 0].copy()
    index = np.zeros(best.shape, np.uint8)
    for c in range(1, logits.shape[1]):
        better = logits[:, c] > best
        np.copyto(best, logits[:, c], where=better)
        index[better] = c
    return index


def _train_samples(directory: Path, frames: Sequence[int], canvas: tuple[int, int]
                   ) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Un-augmented (x (14,H,W), labels) of every (train layout, frame)."""
    for lay in lp.iter_layouts(directory, "train", frames, canvas):
        for step, explored in zip(lay.steps, lay.explored, strict=True):
            yield encode_input(lay.labels, lay.path, int(step), explored), lay.labels


def prior_scores(directory: Path, split: str, frames: Sequence[int],
                 canvas: tuple[int, int]) -> dict[str, object]:
    """PA and room mIoU on the split's inside pixels of FrequencyPrior and LayoutPrior, both fitted on train.

    FrequencyPrior is fitted on each train layout's map once (as ``iter_train_labels`` gives them),
    LayoutPrior on every (train layout, frame). Unexplored pixels of FrequencyPrior's global map do
    not depend on the input, so its map is computed once (``keep_observed`` off, all unexplored).
    """
    import torch

    from predictors import FrequencyPrior, LayoutPrior

    freq = FrequencyPrior(keep_observed=False)
    freq.fit_prior(lay.labels for lay in lp.iter_layouts(directory, "train", frames[:1], canvas))
    layout = LayoutPrior()
    layout.fit_samples(_train_samples(directory, frames, canvas))
    freq.eval()
    layout.eval()
    cms = {name: np.zeros((NUM_CLASSES, NUM_CLASSES), np.int64) for name in ("FrequencyPrior", "LayoutPrior")}
    inside_pixels = 0
    with torch.no_grad():
        blank = torch.zeros((1, NUM_CHANNELS, *canvas), dtype=torch.float32)
        freq_map = first_argmax(freq.net(blank, torch.zeros(1, dtype=torch.long))[0].numpy())[0]
        for lay in lp.iter_layouts(directory, split, frames, canvas):
            x = np.stack([encode_input(lay.labels, lay.path, int(s), e)
                          for s, e in zip(lay.steps, lay.explored, strict=True)])
            query = torch.zeros(x.shape[0], dtype=torch.long)  # the global map does not depend on q
            labels = np.broadcast_to(lay.labels, lay.explored.shape)
            inside = mf.region_masks(labels, lay.explored)["inside"]
            inside_pixels += int(inside.sum())
            freq_pred = np.broadcast_to(freq_map, labels.shape)
            cms["FrequencyPrior"] += mf.confusion_matrix(freq_pred, labels, inside)
            pred = first_argmax(layout.net(torch.from_numpy(x), query)[0].numpy())
            cms["LayoutPrior"] += mf.confusion_matrix(pred, labels, inside)
    scores: dict[str, object] = {"inside_pixels": inside_pixels, "fit_maps": int(freq.net.num_maps),
                                 "fit_samples": int(layout.net.num_samples)}
    for name, cm in cms.items():
        scores[name] = {"pa": mf.pixel_accuracy(cm), "miou": mf.mean_iou(cm)}
    return scores


def frames_text(frames: Sequence[int]) -> str:
    """Sorted frame indices written as runs: ``[0, 1, 2, 5]`` -> ``"0-2,5"``."""
    runs: list[list[int]] = []
    for f in frames:
        if runs and f == runs[-1][-1] + 1:
            runs[-1].append(f)
        else:
            runs.append([f])
    return ",".join(f"{r[0]}-{r[-1]}" if len(r) > 1 else str(r[0]) for r in runs)


def _pct(v: float | None) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100 * v:.1f}"


def markdown(result: dict) -> str:
    """The report as markdown tables."""
    m, split = result["mirror"], result["split"]
    lines = [
        f"Leak probe: {result['dataset']} ({split}, {result['layouts'][split]} layouts, frames "
        f"{frames_text(result['frames'])}, {m['evaluated_frames']} frames evaluated, canvas "
        f"{result['canvas'][0]}x{result['canvas'][1]}; mirror point searched on {result['layouts']['train']} "
        "train layouts)",
        "",
        "| box | point (row, col) | IoU with footprint box % | gain (points) | unexplored inside covered % |",
        "|---|---|---|---|---|",
        f"| B_obs | - | {_pct(m['observed_iou'])} | - | {_pct(m['observed_coverage'])} |",
    ]
    for name, title in (("centre", "hull with mirror, canvas centre"),
                        ("best", "hull with mirror, best point")):
        e = m[name]
        lines.append(f"| {title} | ({e['point'][0]:.1f}, {e['point'][1]:.1f}) | {_pct(e['iou'])} | "
                     f"{100 * e['gain']:+.1f} | {_pct(e['coverage'])} |")
    lines += ["", "| footprint (over layouts) | " + " | ".join(result["footprint"]) + " |",
              "|---|" + "---|" * len(result["footprint"])]
    rows = (("area share %", "area_share", 100), ("box area share %", "box_area_share", 100),
            ("box centre offset, rows px", "centre_offset_rows_px", 1),
            ("box centre offset, cols px", "centre_offset_cols_px", 1),
            ("box centre offset, distance px", "centre_offset_px", 1))
    for title, key, scale in rows:
        cells = [f"{scale * f[key]['mean']:.1f} ± {scale * f[key]['sd']:.1f}"
                 for f in result["footprint"].values()]
        lines.append(f"| {title} | " + " | ".join(cells) + " |")
    priors = result.get("priors")
    if priors:
        lines += ["", f"| predictor (inside pixels, {priors['inside_pixels']}) | PA % | room mIoU % |",
                  "|---|---|---|"]
        for name in ("FrequencyPrior", "LayoutPrior"):
            lines.append(f"| {name} | {_pct(priors[name]['pa'])} | {_pct(priors[name]['miou'])} |")
    return "\n".join(lines)


def json_ready(value: object) -> object:
    """``value`` with NaN and infinities replaced by None, so the file is strict JSON."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dir", type=Path, help="episode dataset directory (manifest.json + shards)")
    parser.add_argument("--split", choices=("val", "test"), default="val",
                        help="split evaluated (default val)")
    parser.add_argument("--frames", default="0-9",
                        help="recorded frames evaluated, e.g. 0-9 or 0,3,5 (default 0-9)")
    parser.add_argument("--json", type=Path, default=None, help="write every number to this JSON file")
    parser.add_argument("--no-priors", action="store_true", help="skip fitting and scoring the two priors")
    args = parser.parse_args(argv)
    try:
        frames = parse_frames(args.frames)
        result = lp.run_probe(args.dir, args.split, frames)
        if not args.no_priors:
            canvas = (int(result["canvas"][0]), int(result["canvas"][1]))
            result["priors"] = prior_scores(args.dir, args.split, frames, canvas)
    except (UserError, DatasetFormatError) as exc:
        print(f"leak_probe: error: {exc}", file=sys.stderr)
        return 2
    print(markdown(result))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(json_ready(result), indent=2, allow_nan=False) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
