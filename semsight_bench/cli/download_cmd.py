"""`semsight-bench download r2v`: the R2V plan annotations at a pinned commit, verified, into a folder."""

from __future__ import annotations

import argparse
from pathlib import Path

DATASETS = ("r2v",)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("download", help="fetch a public data set (r2v: the real R2V floorplans), verified",
                       description=__doc__ + " The copy is checked (file count and listing sha256) before it "
                       "appears at --out; see docs/real-plans.md.")
    p.add_argument("dataset", choices=DATASETS, help="r2v: Raster-to-Vector annotations (MIT licence)")
    p.add_argument("--out", required=True, type=Path,
                   help="destination folder (new or empty), e.g. data/r2v; a verified copy there is kept")
    p.add_argument("--from", dest="source", type=Path, metavar="FILE.zip|DIR",
                   help="use this repository archive, zip of the folder, checkout or plan folder instead of "
                        "downloading")
    p.add_argument("--timeout", type=float, default=60.0, help="network timeout in seconds (default 60)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from semsight_bench.floorplans.r2v_download import COMMIT, download_r2v  # lazy: cv2/scipy ~1 s

    result = download_r2v(args.out, args.source, timeout=args.timeout)
    if result.reused:
        print(f"{result.out}: already holds the verified R2V copy ({result.count:,} plans, "
              f"commit {COMMIT[:12]})")
    else:
        print(f"{result.out}: {result.count:,} R2V plans, verified (commit {COMMIT[:12]}, "
              f"listing sha256 {result.digest[:16]}...)")
    return 0
