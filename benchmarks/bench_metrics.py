"""Speed of the protocol-v2 metrics: ms per 256x256 sample, fast implementation vs a naive
per-pixel Python loop computing the same quantity, and the speed-up ratio.

Inputs are procedural floorplans (ground truth), "predictions" made from them by relabelling a
few rooms and adding blob noise, random explored masks and random target probabilities. The
naive references are also checked to agree with the fast results. Each row is the median ms per sample
(``--samples`` for the fast forms, ``--naive-samples`` for the loops) with the speed-up over the loop.

    python benchmarks/bench_metrics.py [--samples 16] [--naive-samples 1] [--seed 0]
"""

from __future__ import annotations

import argparse
from collections import deque
from collections.abc import Callable

import cv2
import numpy as np
import torch
from harness import Table, header, time_call, time_items

from semsight_bench.floorplans.procedural import generate_floorplan
from semsight_bench.lightning.foresight_metrics import ForesightMetrics
from semsight_bench.metrics import functional as fn
from semsight_bench.semantics import NUM_CLASSES, OUTSIDE, ROOM_CLASSES


def make_samples(n: int, seed: int):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        labels = generate_floorplan(seed * 1000 + i).labels.astype(np.uint8)
        pred = labels.copy()
        for c in rng.choice(ROOM_CLASSES, 2, replace=False):  # swap a couple of room classes
            pred[labels == c] = rng.choice(ROOM_CLASSES)
        blobs = cv2.resize(rng.random((16, 16)).astype(np.float32), labels.shape[::-1]) > 0.8
        pred[blobs] = rng.integers(0, NUM_CLASSES)
        explored = cv2.resize(rng.random((8, 8)).astype(np.float32), labels.shape[::-1]) < 0.4
        prob = rng.random(labels.shape).astype(np.float32)
        present = [c for c in ROOM_CLASSES if np.any((labels == c) & ~explored)]  # as the eval query rule
        out.append((pred, labels, explored, prob, int(rng.choice(present or list(ROOM_CLASSES)))))
    return out


# ----------------------------------------------------------------------------- naive references
def naive_confusion(pred, labels, explored, inside_only=False):
    cm = [[0] * NUM_CLASSES for _ in range(NUM_CLASSES)]
    h, w = labels.shape
    for r in range(h):
        for c in range(w):
            if not explored[r, c] and not (inside_only and labels[r, c] == OUTSIDE):
                cm[labels[r, c]][pred[r, c]] += 1
    return np.array(cm)


def naive_auc_ap(prob, y, valid):
    """Exact ROC-AUC and AP by sorting the region's pixels in Python (ties: AUC 1/2, AP one threshold)."""
    pairs = sorted((float(prob[r, c]), bool(y[r, c])) for r in range(prob.shape[0])
                   for c in range(prob.shape[1]) if valid[r, c])
    n_pos = sum(t for _, t in pairs)
    n_neg = len(pairs) - n_pos
    auc_num, neg_below, i = 0.0, 0, 0
    while i < len(pairs):  # ascending, one tie group at a time
        j = i
        while j < len(pairs) and pairs[j][0] == pairs[i][0]:
            j += 1
        pos_g = sum(t for _, t in pairs[i:j])
        neg_g = (j - i) - pos_g
        auc_num += pos_g * (neg_below + 0.5 * neg_g)
        neg_below += neg_g
        i = j
    ap, tp, fp, i = 0.0, 0, 0, len(pairs)
    while i > 0:  # descending thresholds
        j = i
        while j > 0 and pairs[j - 1][0] == pairs[i - 1][0]:
            j -= 1
        pos_g = sum(t for _, t in pairs[j:i])
        tp += pos_g
        fp += (i - j) - pos_g
        ap += pos_g / n_pos * tp / (tp + fp)
        i = j
    return auc_num / (n_pos * n_neg), ap


def naive_boundary(labels, tol=2):
    h, w = labels.shape
    out = np.zeros((h, w), dtype=bool)
    for r in range(h):
        for c in range(w):
            v = labels[r, c]
            for rr in range(max(r - tol, 0), min(r + tol + 1, h)):
                for cc in range(max(c - tol, 0), min(c + tol + 1, w)):
                    if labels[rr, cc] != v:
                        out[r, c] = True
    return out


def naive_edges(m, min_area=16, radius=4):
    h, w = m.shape
    ids = np.zeros((h, w), dtype=np.int64)
    classes = []
    seen = np.zeros((h, w), dtype=bool)
    for r in range(h):
        for c in range(w):
            if seen[r, c] or m[r, c] >= len(ROOM_CLASSES):
                continue
            comp, queue = [], deque([(r, c)])
            seen[r, c] = True
            while queue:  # BFS over same-class 8-neighbours
                y, x = queue.popleft()
                comp.append((y, x))
                for dy in (-1, 0, 1):
                    for dx in (-1, 0, 1):
                        yy, xx = y + dy, x + dx
                        if 0 <= yy < h and 0 <= xx < w and not seen[yy, xx] and m[yy, xx] == m[r, c]:
                            seen[yy, xx] = True
                            queue.append((yy, xx))
            if len(comp) >= min_area:
                classes.append(int(m[r, c]))
                for y, x in comp:
                    ids[y, x] = len(classes)
    pairs = set()
    for r in range(h):
        for c in range(w):
            a = ids[r, c]
            if a:
                for rr in range(max(r - radius, 0), min(r + radius + 1, h)):
                    for cc in range(max(c - radius, 0), min(c + radius + 1, w)):
                        b = ids[rr, cc]
                        if b and b != a:
                            pairs.add((min(a, b), max(a, b)))
    counts = np.zeros(fn.NUM_EDGE_TYPES, dtype=np.int64)
    for a, b in pairs:
        lo, hi = sorted((classes[a - 1], classes[b - 1]))
        counts[lo * 6 + hi] += 1
    return counts


def naive_sc(pred, labels, explored):
    filled = np.where(explored, labels, pred)
    return fn.multiset_jaccard(naive_edges(filled), naive_edges(labels))


def naive_ece_brier(prob, y, explored, bins=15):
    cnt, sp, sy = [0] * bins, [0.0] * bins, [0.0] * bins
    brier, n = 0.0, 0
    h, w = prob.shape
    for r in range(h):
        for c in range(w):
            if explored[r, c]:
                continue
            p = float(prob[r, c])
            b = min(int(p * bins), bins - 1)
            cnt[b] += 1
            sp[b] += p
            sy[b] += float(y[r, c])
            brier += (p - float(y[r, c])) ** 2
            n += 1
    return sum(abs(sy[b] - sp[b]) for b in range(bins)) / n, brier / n


# ----------------------------------------------------------------------------- the table
def fast_forms() -> dict[str, tuple[Callable, Callable]]:
    """metric -> (fast form, naive per-pixel form), each a function of one sample."""
    def cm(pred, labels, explored, prob, q):
        return fn.confusion_matrix(pred, labels, fn.evaluation_mask(explored))

    def inside_cm(pred, labels, explored, prob, q):
        return fn.confusion_matrix(pred, labels, fn.region_masks(labels, explored)["inside"])

    def rank(pred, labels, explored, prob, q):
        logit = np.log(prob) - np.log1p(-prob)
        inside = fn.region_masks(labels, explored)["inside"]
        hist = fn.pq_histogram(logit[None], labels[None], np.array([q]), inside[None])
        neg, pos = hist[q, 0], hist[q, 1]
        return fn.roc_auc_from_histogram(neg, pos), fn.average_precision_from_histogram(neg, pos)

    def relaxed(pred, labels, explored, prob, q):
        return fn.confusion_matrix(pred, labels, fn.evaluation_mask(explored) & ~fn.boundary_mask(labels, 2))

    def sc(pred, labels, explored, prob, q):
        return fn.structural_consistency(pred, labels, explored)

    def cal(pred, labels, explored, prob, q):
        valid = fn.evaluation_mask(explored)
        y = labels == q
        return fn.expected_calibration_error(prob, y, valid), fn.brier_score(prob, y, valid)

    return {
        "confusion matrix (PA/FWIoU/F1)": (cm, lambda p, g, e, pr, q: naive_confusion(p, g, e)),
        "inside confusion (mIoU/F1)": (inside_cm, lambda p, g, e, pr, q: naive_confusion(p, g, e, True)),
        "P_q AUC + AP (4096-bin histogram)":
            (rank, lambda p, g, e, pr, q: naive_auc_ap(pr, g == q, ~e & (g != OUTSIDE))),
        "relaxed confusion (tol 2)":
            (relaxed, lambda p, g, e, pr, q: naive_confusion(p, g, e | naive_boundary(g))),
        "SC (completed map)": (sc, lambda p, g, e, pr, q: naive_sc(p, g, e)),
        "ECE + Brier": (cal, lambda p, g, e, pr, q: naive_ece_brier(pr, g == q, e)),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=16, help="samples for the fast implementations")
    ap.add_argument("--naive-samples", type=int, default=1, help="samples for the naive loops (slow)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    samples = make_samples(max(args.samples, args.naive_samples), args.seed)
    naive = samples[: args.naive_samples]
    fn.structural_consistency(samples[0][0], samples[0][1], samples[0][2])  # numba warm-up / cache load
    print(header(f"protocol-v2 metrics, ms per 256x256 sample: median over {len(samples)} samples (naive: "
                 f"{len(naive)})"), flush=True)
    table = Table("metric", ("agrees",))
    for name, (fast, slow) in fast_forms().items():
        atol = 1e-3 if name.startswith("P_q") else 1e-8  # histogram ranking scores: within 1e-3 of exact
        agree = all(  # the naive reference must give the same answer
            np.allclose(np.asarray(fast(*s), dtype=float), np.asarray(slow(*s), dtype=float), atol=atol)
            for s in naive
        )
        table.add_timing(name, time_items(lambda s, f=fast: f(*s), samples), baseline=f"{name}, naive loop",
                         cells=(agree,))
        table.add_timing(f"{name}, naive loop", time_items(lambda s, f=slow: f(*s), naive), cells=("",))

    # The torchmetrics umbrella on a batch of 8 (CPU): every metric of both regions at once.
    b = min(8, len(samples))
    labels = torch.from_numpy(np.stack([s[1] for s in samples[:b]]).astype(np.int64))
    pred = torch.from_numpy(np.stack([s[0] for s in samples[:b]]).astype(np.int64))
    logits = torch.nn.functional.one_hot(pred, NUM_CLASSES).permute(0, 3, 1, 2).float().contiguous()  # NCHW
    explored = torch.from_numpy(np.stack([s[2] for s in samples[:b]]))
    target = torch.logit(torch.from_numpy(np.stack([s[3] for s in samples[:b]])).float(), eps=1e-6)[:, None]
    query = torch.tensor([s[4] for s in samples[:b]])
    name = f"ForesightMetrics.update (B={b}), per sample"
    for label, fused in ((f"{name}, the compiled CPU pass", True), (f"{name}, torch ops", False)):
        metric = ForesightMetrics(fused_cpu=fused)
        timing = time_call(lambda m=metric: m.update(logits, target, labels, explored, query), repeats=3,
                           warmup=1)
        table.add_timing(label, timing, units=b, cells=("",),
                         baseline=f"{name}, torch ops" if fused else None)
    table.print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
