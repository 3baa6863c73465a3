"""Assemble README.md from docs/readme_head.md, docs/sections/*.md (in SECTION_ORDER) and docs/readme_tail.md.

Sections live in separate files so that several people can document their parts at once without
editing one big file; `tests/test_readme.py` fails when README.md is out of date.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SECTION_ORDER = ("results", "floorplans", "simulator", "generate", "data", "predictors", "metrics", "navigation",
                 "benchmark")


def build() -> str:
    docs = ROOT / "docs"
    parts = [(docs / "readme_head.md").read_text()]
    names = {p.stem for p in (docs / "sections").glob("*.md")}
    missing = [n for n in SECTION_ORDER if n not in names]
    extra = sorted(names - set(SECTION_ORDER))
    if missing or extra:
        raise SystemExit(f"docs/sections: missing {missing}, not in SECTION_ORDER {extra}")
    parts += [(docs / "sections" / f"{n}.md").read_text() for n in SECTION_ORDER]
    parts.append((docs / "readme_tail.md").read_text())
    return "\n".join(p.rstrip("\n") + "\n" for p in parts)


if __name__ == "__main__":
    text = build()
    if "--check" in sys.argv:
        current = (ROOT / "README.md").read_text()
        sys.exit(0 if current == text else "README.md is out of date: run python docs/build_readme.py")
    (ROOT / "README.md").write_text(text)
    print(f"wrote README.md ({len(text.splitlines())} lines)")
