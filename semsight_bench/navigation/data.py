"""Navigation layouts from a `semsight-bench generate` directory (ground truth is in the shards).

Shards store labels but no room instances; the plans rebuilt here get instances derived from the
labels (8-connected components of each room class), which is all navigation needs. The simulator
config of the dataset (``manifest.config["sim"]``) gives navigation the same step and sensor.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from semsight_bench import semantics as sem
from semsight_bench.dataset.format import DatasetFormatError, load_manifest, read_shard
from semsight_bench.errors import UserError
from semsight_bench.floorplans.types import Floorplan
from semsight_bench.sim import SimConfig


def instances_from_labels(labels: np.ndarray) -> np.ndarray:
    """Room instance ids (1..N) as 8-connected components of each room class, 0 elsewhere."""
    inst = np.zeros(labels.shape, np.int32)
    next_id = 1
    for cls in sem.ROOM_CLASSES:
        n, comp = cv2.connectedComponents((labels == cls).astype(np.uint8), connectivity=8)
        if n > 1:
            m = comp > 0
            inst[m] = comp[m] + (next_id - 1)
            next_id += n - 1
    return inst


def load_split_plans(data_dir: str | Path, split: str = "test", max_layouts: int | None = None):
    """(plans, SimConfig of the dataset, manifest) for one split, in shard order."""
    data_dir = Path(data_dir)
    if not data_dir.is_dir():
        raise UserError(f"--data {data_dir}: directory not found")
    manifest = load_manifest(data_dir)
    try:
        shards = manifest.shards_of(split)
    except DatasetFormatError as exc:
        raise UserError(f"--split: {exc}") from exc
    if not shards:
        raise UserError(f"{data_dir}: the dataset has no layouts in split {split!r}")
    sim_dict = manifest.config.get("sim", {}) if isinstance(manifest.config, dict) else {}
    try:
        sim_config = SimConfig.from_dict(sim_dict or {})
    except UserError as exc:
        raise UserError(f"{data_dir}/manifest.json: config.sim: {exc}") from exc
    plans: list[Floorplan] = []
    for info in shards:
        shard = read_shard(data_dir / info.file, info.sha256)
        for i in range(shard.num_layouts):
            labels = np.ascontiguousarray(shard.labels[i])
            plans.append(Floorplan(labels, instances_from_labels(labels), "dataset", str(shard.layout_ids[i]),
                                   meta={"split": split, "shard": info.file}))
            if max_layouts is not None and len(plans) >= max_layouts:
                return plans, sim_config, manifest
    return plans, sim_config, manifest
