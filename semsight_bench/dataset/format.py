"""The on-disk episode dataset format (docs/generate.md): manifest and `.npz` shards.

This module is the single reader and writer of the format. Writes are atomic (temp file in the
same directory, fsync, rename) so a crash never leaves a half-written shard or manifest under its
final name. Every read validates what it finds and raises `DatasetFormatError` naming the file
and the problem.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from semsight_bench import semantics as sem
from semsight_bench.files import atomic_write_bytes, sha256_file

FORMAT_NAME = "semsight-episodes"
FORMAT_VERSION = 1
MANIFEST_NAME = "manifest.json"
SPLITS = ("train", "val", "test")
REQUIRED_ARRAYS = ("labels", "path", "frame_steps", "explored", "layout_ids", "seeds")


class DatasetFormatError(ValueError):
    """A dataset directory, manifest or shard that does not follow the format."""


@dataclass(frozen=True)
class ShardInfo:
    """One manifest entry: shard file name (relative to the dataset dir), split, layout count, checksum."""

    file: str
    split: str
    layouts: int
    sha256: str


@dataclass
class Manifest:
    """A dataset's manifest: generation config, shard list, class frequencies, any extra top-level keys."""

    config: dict[str, Any]
    shards: list[ShardInfo]
    class_frequencies: list[float] = field(default_factory=lambda: [0.0] * sem.NUM_CLASSES)
    extra: dict[str, Any] = field(default_factory=dict)

    def shards_of(self, split: str) -> list[ShardInfo]:
        if split not in SPLITS:
            raise DatasetFormatError(f"unknown split {split!r}; expected one of {', '.join(SPLITS)}")
        return [s for s in self.shards if s.split == split]

    def to_json(self) -> dict[str, Any]:
        return {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "config": self.config,
            "shards": [vars(s) for s in self.shards],
            "class_frequencies": [float(f) for f in self.class_frequencies],
            **self.extra,
        }


@dataclass
class ShardData:
    """Arrays of one shard, exactly as stored (``explored`` stays bit-packed)."""

    labels: np.ndarray  # (L,H,W) uint8
    path: np.ndarray  # (L,S+1,2) float32
    frame_steps: np.ndarray  # (L,F) int16
    explored: np.ndarray  # (L,F,H,ceil(W/8)) uint8, packbits along the last axis
    layout_ids: np.ndarray  # (L,) str
    seeds: np.ndarray  # (L,) int64
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def num_layouts(self) -> int:
        return int(self.labels.shape[0])

    @property
    def width(self) -> int:
        return int(self.labels.shape[2])

    def explored_frame(self, layout: int, frame: int) -> np.ndarray:
        """Unpacked (H,W) bool explored mask of one frame."""
        return unpack_explored(self.explored[layout, frame], self.width)

    def arrays(self) -> dict[str, np.ndarray]:
        """Every array by its stored name: the required ones, then ``extra``."""
        return {**{name: getattr(self, name) for name in REQUIRED_ARRAYS}, **self.extra}


def pack_explored(mask: np.ndarray) -> np.ndarray:
    """Bit-pack a boolean (..., H, W) mask along the last axis (the stored form)."""
    return np.packbits(mask.astype(bool), axis=-1)


def unpack_explored(packed: np.ndarray, width: int) -> np.ndarray:
    """Inverse of `pack_explored` for a known width."""
    return np.unpackbits(packed, axis=-1, count=width).astype(bool)


def read_json_file(path: str | os.PathLike, missing: str | None, error: type[Exception] = DatasetFormatError,
                   hint: str = "") -> Any:
    """Parse a JSON file; a missing file raises ``error("{path}: {missing}")`` (or returns None when
    ``missing`` is None) and undecodable content raises ``error("{path}: not valid JSON (...){hint}")``."""
    path = Path(path)
    if not path.is_file():
        if missing is None:
            return None
        raise error(f"{path}: {missing}")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise error(f"{path}: not valid JSON ({exc}){hint}") from exc


def validate_shard_arrays(arrays: dict[str, np.ndarray], where: str) -> None:
    """Check names, dtypes and mutually consistent shapes; raise DatasetFormatError naming ``where``."""
    missing = [k for k in REQUIRED_ARRAYS if k not in arrays]
    if missing:
        raise DatasetFormatError(f"{where}: missing array(s) {', '.join(missing)}")
    labels, path, steps, explored = (arrays["labels"], arrays["path"], arrays["frame_steps"],
                                     arrays["explored"])
    expect = {"labels": np.uint8, "path": np.float32, "frame_steps": np.int16, "explored": np.uint8,
              "seeds": np.int64}
    for name, dtype in expect.items():
        if arrays[name].dtype != dtype:
            raise DatasetFormatError(f"{where}: array '{name}' has dtype {arrays[name].dtype}, expected "
                                     f"{np.dtype(dtype)}")
    if arrays["layout_ids"].dtype.kind not in "U":
        raise DatasetFormatError(f"{where}: array 'layout_ids' must be str, got dtype "
                                 f"{arrays['layout_ids'].dtype}")
    if labels.ndim != 3:
        raise DatasetFormatError(f"{where}: 'labels' must be (L,H,W), got shape {labels.shape}")
    n, h, w = labels.shape
    checks = {
        "path": (path.ndim == 3 and path.shape[0] == n and path.shape[2] == 2, "(L,S+1,2)"),
        "frame_steps": (steps.ndim == 2 and steps.shape[0] == n, "(L,F)"),
        "explored": (
            explored.ndim == 4 and explored.shape[:3] == (n, steps.shape[1] if steps.ndim == 2 else -1, h)
            and explored.shape[3] == (w + 7) // 8,
            f"(L,F,H,ceil(W/8)) = ({n},F,{h},{(w + 7) // 8})",
        ),
        "layout_ids": (arrays["layout_ids"].shape == (n,), f"({n},)"),
        "seeds": (arrays["seeds"].shape == (n,), f"({n},)"),
    }
    for name, (ok, shape) in checks.items():
        if not ok:
            raise DatasetFormatError(f"{where}: array '{name}' has shape {arrays[name].shape}, expected "
                                     f"{shape}")
    if labels.size and int(labels.max()) >= sem.NUM_CLASSES:
        raise DatasetFormatError(f"{where}: 'labels' holds code {int(labels.max())}, outside "
                                 f"0-{sem.NUM_CLASSES - 1}")
    if steps.size and (int(steps.min()) < 0 or int(steps.max()) > path.shape[1] - 1):
        raise DatasetFormatError(f"{where}: 'frame_steps' outside 0..{path.shape[1] - 1}")


def write_shard(path: str | os.PathLike, data: ShardData) -> str:
    """Validate and atomically write a shard; return its sha256.

    The archive is written deterministically (fixed member order and zip timestamps), so the same
    arrays always give the same bytes.
    """
    arrays = data.arrays()
    validate_shard_arrays(arrays, str(path))
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=6) as zf:
        for name in sorted(arrays):
            member = io.BytesIO()
            np.lib.format.write_array(member, np.ascontiguousarray(arrays[name]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, member.getvalue(), compresslevel=6)
    payload = buf.getvalue()
    atomic_write_bytes(path, payload)
    return hashlib.sha256(payload).hexdigest()


def read_shard(path: str | os.PathLike, sha256: str | None = None) -> ShardData:
    """Read and validate a shard; with ``sha256`` also verify its checksum first."""
    path = Path(path)
    if not path.is_file():
        raise DatasetFormatError(f"{path}: shard file not found")
    if sha256 is not None:
        actual = sha256_file(path)
        if actual != sha256:
            raise DatasetFormatError(f"{path}: checksum mismatch (manifest {sha256[:12]}..., file "
                                     f"{actual[:12]}...); the shard is corrupt or was changed")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
        raise DatasetFormatError(f"{path}: unreadable shard ({type(exc).__name__}: {exc}); it may be "
                                 "truncated") from exc
    validate_shard_arrays(arrays, str(path))
    extra = {k: v for k, v in arrays.items() if k not in REQUIRED_ARRAYS}
    return ShardData(**{k: arrays[k] for k in REQUIRED_ARRAYS}, extra=extra)


def write_manifest(directory: str | os.PathLike, manifest: Manifest) -> None:
    data = json.dumps(manifest.to_json(), indent=2).encode()
    atomic_write_bytes(Path(directory) / MANIFEST_NAME, data + b"\n")


def load_manifest(directory: str | os.PathLike) -> Manifest:
    """Load and validate ``DIR/manifest.json``; raise DatasetFormatError with the file and the problem."""
    path = Path(directory) / MANIFEST_NAME
    raw = read_json_file(path, f"manifest not found (is {directory} a `semsight-bench generate` output "
                               "directory?)")
    if not isinstance(raw, dict):
        raise DatasetFormatError(f"{path}: top level must be an object")
    if raw.get("format") != FORMAT_NAME:
        raise DatasetFormatError(f"{path}: field 'format' is {raw.get('format')!r}, expected {FORMAT_NAME!r}")
    if raw.get("version") != FORMAT_VERSION:
        raise DatasetFormatError(f"{path}: field 'version' is {raw.get('version')!r}, this code reads "
                                 f"version {FORMAT_VERSION}")
    for key, kind in (("config", dict), ("shards", list), ("class_frequencies", list)):
        if not isinstance(raw.get(key), kind):
            raise DatasetFormatError(f"{path}: field '{key}' missing or not a {kind.__name__}")
    shards = []
    for i, entry in enumerate(raw["shards"]):
        if not isinstance(entry, dict) or not {"file", "split", "layouts", "sha256"} <= set(entry):
            raise DatasetFormatError(f"{path}: shards[{i}] must have file, split, layouts, sha256")
        if entry["split"] not in SPLITS:
            raise DatasetFormatError(f"{path}: shards[{i}].split is {entry['split']!r}, expected one of "
                                     f"{', '.join(SPLITS)}")
        shards.append(ShardInfo(str(entry["file"]), str(entry["split"]), int(entry["layouts"]),
                                str(entry["sha256"])))
    freqs = raw["class_frequencies"]
    if len(freqs) != sem.NUM_CLASSES:
        raise DatasetFormatError(f"{path}: 'class_frequencies' has {len(freqs)} entries, expected "
                                 f"{sem.NUM_CLASSES}")
    extra = {k: v for k, v in raw.items()
             if k not in {"format", "version", "config", "shards", "class_frequencies"}}
    return Manifest(config=raw["config"], shards=shards, class_frequencies=[float(f) for f in freqs],
                    extra=extra)
