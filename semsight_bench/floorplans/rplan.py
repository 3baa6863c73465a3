"""RPLAN PNG loader and writer (docs/floorplans.md, "RPLAN loader").

An RPLAN file is a 4-channel 8-bit PNG: channel 0 boundary (127 exterior wall, 255 front door),
channel 1 category (codes 0-17), channel 2 room instance (0 = not a room), channel 3 inside mask
(255 inside). OpenCV returns B,G,R,A, i.e. PNG channels 2,1,0,3, so every access goes through the PNG
meaning (``_PNG_TO_CV``). Plans are kept exactly as the file draws them (RPLAN's scale and placement,
no refitting or re-centring), and nothing assumes an outside margin, so a plan a frame trimmed to its
footprint converts and writes back the same. A bad file raises a one-line `UserError` naming it.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from semsight_bench import semantics as sem
from semsight_bench.errors import UserError
from semsight_bench.files import atomic_write_bytes
from semsight_bench.floorplans.types import Floorplan

#: PNG channel meaning -> OpenCV (BGRA) index.
BOUNDARY, CATEGORY, INSTANCE, INSIDE = 0, 1, 2, 3
_PNG_TO_CV = {BOUNDARY: 2, CATEGORY: 1, INSTANCE: 0, INSIDE: 3}
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_IEND = b"IEND\xaeB`\x82"
EXTERIOR_WALL_VALUE, FRONT_DOOR_VALUE = 127, 255

#: RPLAN codes used when converting channel codes back (bedroom -> second room, largest -> master).
CHANNEL_TO_RPLAN = np.array([7, 0, 2, 3, 9, 11, 17, 16, 15, 13], np.uint8)
RPLAN_EXTERIOR_WALL, RPLAN_MASTER = 14, 1
#: Walls within this many px (Chebyshev) of outside are exterior walls when writing RPLAN codes.
EXTERIOR_REACH = 3


def _decode(path: Path) -> np.ndarray:
    """Read and decode one PNG with all its channels; UserError for missing, non-PNG or truncated files."""
    if not path.exists():
        raise UserError(f"{path}: file not found")
    if not path.is_file():
        raise UserError(f"{path}: not a file")
    data = path.read_bytes()
    if not data.startswith(_PNG_SIGNATURE):
        raise UserError(f"{path}: not a PNG file (bad signature)")
    if _PNG_IEND not in data[-16:]:
        raise UserError(f"{path}: truncated PNG (no IEND chunk at the end)")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise UserError(f"{path}: corrupt PNG (decoder failed)")
    return img


def load_rplan(path: str | Path, size: tuple[int, int] | None = (256, 256)) -> Floorplan:
    """Load one RPLAN PNG as a `Floorplan` (labels = channel codes via semantics.rplan_to_channels).

    ``size`` is the expected (H, W); None accepts any size. The boundary channel overrides the
    category where they disagree (127 -> wall, 255 -> front door); instance ids are kept on room
    cells only.
    """
    path = Path(path)
    img = _decode(path)
    if img.dtype != np.uint8:
        raise UserError(f"{path}: expected 8-bit channels, got {img.dtype}")
    channels = 1 if img.ndim == 2 else img.shape[2]
    if channels != 4:
        raise UserError(f"{path}: expected 4 channels (boundary, category, instance, inside), got {channels}")
    if size is not None and img.shape[:2] != tuple(size):
        raise UserError(f"{path}: expected size {size[0]}x{size[1]}, got {img.shape[0]}x{img.shape[1]}")
    boundary, category, instance, inside = (img[..., _PNG_TO_CV[ch]]
                                            for ch in (BOUNDARY, CATEGORY, INSTANCE, INSIDE))
    if int(category.max()) >= sem.NUM_RPLAN_CODES:
        bad = np.unique(category[category >= sem.NUM_RPLAN_CODES])
        raise UserError(f"{path}: category codes outside 0-17: {bad[:8].tolist()}")
    if not inside.any():
        raise UserError(f"{path}: empty interior (inside mask channel is all 0)")
    labels = sem.rplan_to_channels(category)
    labels[boundary == EXTERIOR_WALL_VALUE] = sem.WALL
    labels[boundary == FRONT_DOOR_VALUE] = sem.ENTRANCE_DOOR
    is_room = np.isin(labels, sem.ROOM_CLASSES)
    if not is_room.any():
        raise UserError(f"{path}: empty interior (no room category inside)")
    instances = np.where(is_room, instance, 0).astype(np.int32)
    return Floorplan(labels=np.ascontiguousarray(labels), instances=instances, source="rplan", id=path.stem,
                     meta={"path": str(path)})


def list_rplan_files(directory: str | Path, split_file: str | Path | None = None) -> list[Path]:
    """Sorted RPLAN PNGs of ``directory``, or the ones a split file names (one per line, '#' comments)."""
    directory = Path(directory)
    if not directory.is_dir():
        raise UserError(f"{directory}: not a directory")
    if split_file is None:
        files = sorted(p for p in directory.iterdir() if p.suffix.lower() == ".png" and p.is_file())
        if not files:
            raise UserError(f"{directory}: no .png files")
        return files
    split_file = Path(split_file)
    if not split_file.is_file():
        raise UserError(f"{split_file}: split file not found")
    names = []
    for line in split_file.read_text().splitlines():
        name = line.split("#", 1)[0].strip()
        if name:
            names.append(name if name.lower().endswith(".png") else name + ".png")
    if not names:
        raise UserError(f"{split_file}: split file lists no plans")
    files = [directory / n for n in names]
    missing = [f.name for f in files if not f.is_file()]
    if missing:
        raise UserError(f"{split_file}: {len(missing)} listed plan(s) missing from {directory}: "
                        f"{', '.join(missing[:5])}")
    return files


def rplan_paths(path: str | Path, split_file: str | Path | None = None) -> list[Path]:
    """A single PNG file or a directory (optionally filtered by a split file) as a list of paths."""
    path = Path(path)
    if path.is_dir():
        return list_rplan_files(path, split_file)
    if split_file is not None:
        raise UserError(f"{path}: a split file needs a directory, not a file")
    if not path.exists():
        raise UserError(f"{path}: file not found")
    return [path]


def iter_rplan(path: str | Path, split_file: str | Path | None = None,
               size: tuple[int, int] | None = (256, 256)) -> Iterator[Floorplan]:
    """Load every plan of a file or directory, in sorted (or split-file) order."""
    for p in rplan_paths(path, split_file):
        yield load_rplan(p, size=size)


def floorplan_to_rplan(plan: Floorplan) -> tuple[np.ndarray, np.ndarray]:
    """RPLAN category codes and instance ids for a channel-code plan (e.g. a procedural one).

    Walls within 3 px of outside become exterior wall (14), the others interior wall (16); beyond
    the array counts as outside, so a footprint trimmed to the array's edge keeps its exterior wall.
    The largest bedroom is the master room (1), other bedrooms second rooms (7). Loading the result
    maps back to exactly ``plan.labels``.
    """
    labels = plan.labels
    codes = CHANNEL_TO_RPLAN[labels]
    r = EXTERIOR_REACH
    outside = np.pad(labels == sem.OUTSIDE, r, constant_values=True).astype(np.uint8)
    near_out = cv2.dilate(outside, np.ones((2 * r + 1, 2 * r + 1), np.uint8))[r:-r, r:-r].astype(bool)
    codes[(labels == sem.WALL) & near_out] = RPLAN_EXTERIOR_WALL
    bedrooms = [r for r in plan.rooms if r.cls == sem.BEDROOM]
    if bedrooms:
        master = max(bedrooms, key=lambda r: (r.area, -r.instance))
        codes[(plan.instances == master.instance) & (labels == sem.BEDROOM)] = RPLAN_MASTER
    inst = plan.instances
    if inst.size and int(inst.max()) > 255:
        raise UserError(f"floorplan {plan.id}: more than 255 room instances cannot be stored in RPLAN format")
    return codes, inst.astype(np.uint8)


def write_rplan_png(path: str | Path, labels_rplan_codes: np.ndarray, instances: np.ndarray,
                    boundary: np.ndarray | None = None, inside: np.ndarray | None = None) -> Path:
    """Write an RPLAN-format PNG atomically (temp file + rename).

    ``boundary`` defaults to 127 on exterior-wall codes (14) and 255 on front-door codes (15);
    ``inside`` to 255 everywhere except the external area (13).
    """
    path = Path(path)
    codes = np.asarray(labels_rplan_codes)
    if codes.ndim != 2 or np.asarray(instances).shape != codes.shape:
        raise UserError(f"{path}: codes and instances must be equal 2-D shapes, got {codes.shape} and "
                        f"{np.shape(instances)}")
    if codes.size and (codes.min() < 0 or codes.max() >= sem.NUM_RPLAN_CODES):
        raise UserError(f"{path}: category codes outside 0-17")
    if boundary is None:
        boundary = np.where(codes == 14, EXTERIOR_WALL_VALUE, 0) + np.where(codes == 15, FRONT_DOOR_VALUE, 0)
    if inside is None:
        inside = np.where(codes == 13, 0, 255)
    png = [None] * 4
    for ch, arr in ((BOUNDARY, boundary), (CATEGORY, codes), (INSTANCE, instances), (INSIDE, inside)):
        png[_PNG_TO_CV[ch]] = np.asarray(arr).astype(np.uint8)
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(np.stack(png, axis=-1)))
    if not ok:
        raise UserError(f"{path}: PNG encoding failed")
    atomic_write_bytes(path, buf.tobytes())
    return path
