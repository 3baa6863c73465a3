"""Fetch and verify the R2V annotations: `semsight-bench download r2v` (docs/real-plans.md).

The 1,279 Raster-to-Vector plan files live in the public repository
art-programmer/FloorplanTransformation (MIT licence), folder ``data/floorplan_representation``. This
module takes them from that repository's archive at one pinned commit (or from a zip or folder the
user already has), keeps only the plan ``.txt`` files with their relative paths, and checks them
against a pinned count and listing digest before anything appears at the destination, so a
benchmark config that names the folder always reads the same bytes.

Atomicity: files are written into a temporary sibling of the destination, verified there, then the
folder is renamed into place; on any error the temporary folder is removed and the destination is
left as it was.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import sys
import tempfile
import urllib.error
import urllib.parse
import urllib.request
import zipfile
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from semsight_bench.errors import UserError

REPOSITORY = "art-programmer/FloorplanTransformation"
#: The commit whose tree holds the whole annotation folder (of the two known to add it, the later).
COMMIT = "c019493648dcaa3790f46a6e6ce98e6dae56716d"
FOLDER = "data/floorplan_representation"
ARCHIVE_URL = f"https://codeload.github.com/{REPOSITORY}/zip/{COMMIT}"
LICENSE = "MIT"
#: Number of plan files in the folder at ``COMMIT``.
PLAN_COUNT = 1279
#: sha256 of the listing (see `listing_digest`) of the plan files at ``COMMIT``.
LISTING_SHA256 = "1f23898589eec9ea3c6c0cf27b8927225baa9a687570a52f6a84784f2dab5dfa"
SOURCE_NAME = "SOURCE.json"
DEFAULT_TIMEOUT_S = 60.0
_CHUNK = 1 << 20

#: The last four path parts of a plan file.
_PLAN_PATH = re.compile(r"[0-9a-f]{2}/[0-9a-f]{2}/[0-9a-f]{28}/[0-9]{4}\.txt")


@dataclass(frozen=True)
class DownloadResult:
    """What `download_r2v` did: where the copy is, how many plans, and whether it was already there."""

    out: Path
    count: int
    digest: str
    reused: bool


def listing_digest(hashes: dict[str, str]) -> str:
    """sha256 of the sorted lines ``relative/path<TAB>sha256-of-bytes<LF>``: one value for a whole copy."""
    text = "".join(f"{rel}\t{hashes[rel]}\n" for rel in sorted(hashes))
    return hashlib.sha256(text.encode()).hexdigest()


def folder_hashes(root: Path) -> dict[str, str]:
    """{relative posix path: sha256} of every ``.txt`` file below ``root`` (the copy as a reader sees it)."""
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in root.rglob("*.txt") if p.is_file()}


def is_verified_copy(folder: Path) -> bool:
    """True when ``folder`` holds a ``SOURCE.json`` of the pinned commit and exactly the pinned plan files."""
    try:
        record = json.loads((folder / SOURCE_NAME).read_text())
    except (OSError, ValueError):
        return False
    pinned = {"commit": COMMIT, "count": PLAN_COUNT, "digest": LISTING_SHA256}
    if not isinstance(record, dict) or any(record.get(k) != v for k, v in pinned.items()):
        return False
    hashes = folder_hashes(folder)
    return len(hashes) == PLAN_COUNT and listing_digest(hashes) == LISTING_SHA256


def _is_junk(parts: tuple[str, ...]) -> bool:
    """macOS metadata and other hidden entries (``.DS_Store``, ``__MACOSX/``, ``._name``)."""
    return any(p.startswith(".") or p == "__MACOSX" for p in parts)


def plan_root(paths: Iterable[str], where: str) -> tuple[str, dict[str, str]]:
    """(root, {relative plan path: member path}) for the plan files among ``paths`` (posix, relative).

    The root is the folder above the ``<2 hex>/<2 hex>/<28 hex>/<NNNN>.txt`` layout, so an archive of
    the repository, a zip of the folder alone, a checkout or the folder itself all work. Several
    candidate roots are narrowed to those named ``floorplan_representation``; more than one left
    is an error naming them.
    """
    by_root: dict[str, dict[str, str]] = {}
    for name in paths:
        parts = PurePosixPath(name).parts
        if len(parts) < 4 or _is_junk(parts) or not _PLAN_PATH.fullmatch("/".join(parts[-4:])):
            continue
        by_root.setdefault("/".join(parts[:-4]), {})["/".join(parts[-4:])] = name
    if not by_root:
        raise UserError(f"{where}: no R2V plan files (<2 hex>/<2 hex>/<28 hex>/<NNNN>.txt) found")
    roots = sorted(by_root)
    if len(roots) > 1:
        named = [r for r in roots if PurePosixPath(r).name == "floorplan_representation"]
        roots = named or roots
    if len(roots) > 1:
        shown = ", ".join(r or "." for r in roots[:3]) + (", ..." if len(roots) > 3 else "")
        raise UserError(f"{where}: plan files in several folders ({shown}); pass the one to use")
    return roots[0], by_root[roots[0]]


def _zip_plans(path: Path) -> Iterator[tuple[str, bytes]]:
    """(relative plan path, bytes) of the plan files of a zip archive."""
    try:
        zf = zipfile.ZipFile(path)
    except zipfile.BadZipFile:
        raise UserError(f"{path}: not a zip archive") from None
    with zf:
        names = [i.filename for i in zf.infolist() if not i.is_dir()]
        _, members = plan_root(names, str(path))
        for rel in sorted(members):
            try:
                yield rel, zf.read(members[rel])
            except (zipfile.BadZipFile, OSError, RuntimeError) as exc:
                raise UserError(f"{path}: cannot read {members[rel]} ({exc})") from None


def _dir_plans(path: Path) -> Iterator[tuple[str, bytes]]:
    """(relative plan path, bytes) of the plan files below a folder (checkout, folder, or plans)."""
    names = [p.relative_to(path).as_posix() for p in path.rglob("*.txt") if p.is_file()]
    _, members = plan_root(names, str(path))
    for rel in sorted(members):
        yield rel, (path / members[rel]).read_bytes()


def fetch(url: str, dest: Path, timeout: float = DEFAULT_TIMEOUT_S) -> Path:
    """Stream ``url`` into ``dest``; one-line `UserError` when the network or the server fails."""
    hint = f"or fetch {url} another way and pass it with --from FILE.zip"
    host = urllib.parse.urlsplit(url).netloc or url
    try:
        with urllib.request.urlopen(url, timeout=timeout) as response, open(dest, "wb") as f:
            while chunk := response.read(_CHUNK):
                f.write(chunk)
    except urllib.error.HTTPError as exc:
        raise UserError(f"download r2v: {host} answered HTTP {exc.code} {exc.reason}; {hint}") from None
    except urllib.error.URLError as exc:
        raise UserError(f"download r2v: cannot reach {host} ({exc.reason}); check the network, "
                        f"{hint}") from None
    except TimeoutError:
        raise UserError(f"download r2v: no answer from {host} within {timeout:g} s; {hint}") from None
    except OSError as exc:
        raise UserError(f"download r2v: {host}: {exc}; {hint}") from None
    return dest


def _check_out(out: Path) -> bool:
    """True when ``out`` already holds the verified copy; error when it holds anything else."""
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a folder")
    if not out.is_dir() or not any(out.iterdir()):
        return False
    if is_verified_copy(out):
        return True
    raise UserError(f"--out {out}: not empty and not a verified R2V copy; choose a new or empty folder")


def _write_plans(plans: Iterable[tuple[str, bytes]], dest: Path, where: str) -> None:
    """Write the plan files below ``dest``, then check their count and listing digest (from disk)."""
    for rel, data in plans:
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
    hashes = folder_hashes(dest)
    if len(hashes) != PLAN_COUNT:
        raise UserError(f"{where}: {len(hashes)} plan files, expected {PLAN_COUNT:,} "
                        f"(the R2V annotations at commit {COMMIT[:12]})")
    digest = listing_digest(hashes)
    if digest != LISTING_SHA256:
        raise UserError(f"{where}: the {PLAN_COUNT:,} plan files differ from the R2V annotations at commit "
                        f"{COMMIT[:12]} (listing sha256 {digest[:16]}..., expected {LISTING_SHA256[:16]}...)")


def download_r2v(out: str | Path, source: str | Path | None = None,
                 timeout: float = DEFAULT_TIMEOUT_S) -> DownloadResult:
    """Put the verified R2V plan files into ``out``, from the pinned archive or ``source`` (zip or folder)."""
    out = Path(out)
    if _check_out(out):
        return DownloadResult(out, PLAN_COUNT, LISTING_SHA256, reused=True)
    src = None if source is None else Path(source)
    if src is not None and not src.exists():
        raise UserError(f"--from {src}: not found")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    try:
        if src is None:
            print(f"downloading {ARCHIVE_URL}", file=sys.stderr)
            archive = fetch(ARCHIVE_URL, tmp / "archive.zip", timeout)
            plans, where = _zip_plans(archive), ARCHIVE_URL
        elif src.is_dir():
            plans, where = _dir_plans(src), str(src)
        else:
            plans, where = _zip_plans(src), str(src)
        staged = tmp / "plans"
        staged.mkdir()
        _write_plans(plans, staged, where)
        record = {"repository": REPOSITORY, "commit": COMMIT, "folder": FOLDER, "url": ARCHIVE_URL,
                  "license": LICENSE, "count": PLAN_COUNT, "digest": LISTING_SHA256, "digest_rule":
                  "sha256 of the sorted lines 'relative/path<TAB>sha256 of the file bytes<LF>'"}
        (staged / SOURCE_NAME).write_text(json.dumps(record, indent=2) + "\n")  # what the copy is a copy of
        if out.is_dir():
            out.rmdir()  # empty (checked above); a non-empty folder is never replaced
        os.rename(staged, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return DownloadResult(out, PLAN_COUNT, LISTING_SHA256, reused=False)
