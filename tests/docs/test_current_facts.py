"""Docs, docstrings, comments, configs, benchmarks and tests state current facts, readable anywhere.

They may not cite a design document outside the repository, an issue number, the machine they were
written on ("this VM") or the development copy's folder: each means nothing to a reader of the
repository. History and superseded numbers belong in CHANGELOG.md, which is not scanned.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.helpers import ROOT

#: What is scanned: these folders (recursively) and files, relative to the repository root.
SCANNED = ("docs", "README.md", "configs", "benchmarks", "semsight_bench", "predictors", "datamodules",
           "tests")
#: Never scanned: the history file (it may name what was) and this file (it names the patterns).
EXCLUDED = {ROOT / "CHANGELOG.md", Path(__file__).resolve()}
#: Suffixes of binary files kept in those folders (figures, numba caches, data).
BINARY_SUFFIXES = {".png", ".jpg", ".jpeg", ".gif", ".pdf", ".pyc", ".nbi", ".nbc", ".npz", ".npy", ".ckpt",
                   ".zip"}

_DEV = "shared"  # the development copy's folder, spelt in parts so that no file names its path
#: name -> pattern; each match is one offence.
PATTERNS: dict[str, re.Pattern[str]] = {
    "a design document outside the repository": re.compile(r"\bDESIGN\.md\b|\bdesign card\b", re.I),
    # "issue 11", "issues 4", "issue-11 goals", "issue #12"; not "tissue 5" nor "issues are"
    "an issue number": re.compile(r"\bissues?[ _-]?#?\d+\b", re.I),
    # "#23" as a reference: not a hex colour (#1f77b4, "#333"), a heading (## 2), an HTML entity (&#38;),
    # a URL fragment (page#1) or a comment marker followed by text
    "an issue reference #N": re.compile(r"(?<![\w&#/\"'])#\d{1,5}(?![\w\"'-])"),
    "the machine it was written on": re.compile(r"\bthis VM\b", re.I),
    "the development copy's folder": re.compile(re.escape("../" + _DEV) + "|" + re.escape("/work/" + _DEV)),
}


def _scanned_files() -> list[Path]:
    files: list[Path] = []
    for name in SCANNED:
        path = ROOT / name
        candidates = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
        for p in candidates:
            if "__pycache__" in p.parts or p.suffix.lower() in BINARY_SUFFIXES or p.resolve() in EXCLUDED:
                continue
            files.append(p)
    return files


def offences(text: str) -> list[tuple[int, str, str]]:
    """(line number, what, the matched phrase) for every forbidden phrase in ``text``."""
    found = []
    for number, line in enumerate(text.splitlines(), start=1):
        for what, pattern in PATTERNS.items():
            found += [(number, what, m.group(0)) for m in pattern.finditer(line)]
    return found


@pytest.mark.parametrize("text", [
    "the metrics of DESIGN.md section 8", "Dependencies beyond the design card", "the goals of issue 11",
    "Bar (issue 5): Lightning", "issue-11 goals", "see issue #12", "Issues 4 and 5", "fixed in #23.",
    "(#7)", "measured on this VM", "R2V_ROOT = '" + "../" + _DEV + "/data/r2v'", "/work/" + _DEV + "/data",
])
def test_the_patterns_catch_what_they_are_for(text):
    assert offences(text), text


@pytest.mark.parametrize("text", [
    'colour "#1f77b4"', "PALETTE = ['#333', '#d62728']", "x = 1  # noqa: E501", "## 2. Heading",
    "### Tests", "&#38; entity", "page.html#1", "the tissue 5 layers", "issues are reported on stderr",
    "see [metrics.md](metrics.md#keys)", "# comment #", "a 2-core x86_64 VM with no GPU", "this VMware",
    "shared/data next to the checkout", "Path(__file__).parents[2] / 'shared'",
])
def test_the_patterns_leave_legitimate_text_alone(text):
    assert not offences(text), offences(text)


def test_scanned_files_exist():
    files = _scanned_files()
    assert ROOT / "README.md" in files and ROOT / "docs" / "results.md" in files
    assert Path(__file__).resolve() not in {p.resolve() for p in files}


def test_no_file_cites_a_design_document_an_issue_this_vm_or_the_development_copy():
    hits = []
    for path in _scanned_files():
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue  # a binary file under another suffix
        hits += [f"{path.relative_to(ROOT)}:{n}: {what}: {phrase!r}" for n, what, phrase in offences(text)]
    assert not hits, "state the fact or link the repository's own docs instead of:\n" + "\n".join(hits)
