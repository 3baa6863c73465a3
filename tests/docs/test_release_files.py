"""Release files: LICENSE, CITATION.cff and CHANGELOG.md agree with pyproject.toml and with each other."""

from __future__ import annotations

import re
import sys

import yaml

from tests.helpers import ROOT


def _pyproject() -> dict:
    text = (ROOT / "pyproject.toml").read_text()
    if sys.version_info >= (3, 11):
        import tomllib

        return tomllib.loads(text)
    # Python 3.10 has no tomllib: the two [project] keys this file needs, read by pattern
    version = re.search(r'^version\s*=\s*"([^"]+)"', text, flags=re.M)
    licence = re.search(r'^license\s*=\s*\{\s*text\s*=\s*"([^"]+)"', text, flags=re.M)
    return {"project": {"version": version.group(1) if version else None,
                        "license": {"text": licence.group(1) if licence else None}}}


def _citation() -> dict:
    data = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert isinstance(data, dict), "CITATION.cff must be a YAML mapping"
    return data


def test_license_is_mit_as_pyproject_says():
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License")
    assert "Copyright (c) 2026 the semsight-bench authors" in text
    assert _pyproject()["project"]["license"]["text"] == "MIT"


def test_citation_cff_describes_this_release():
    cff = _citation()
    assert cff["cff-version"] == "1.2.0"
    assert cff["title"] == "semsight-bench"
    assert cff["type"] == "software"
    assert cff["license"] == "MIT"
    # a YAML number would turn 0.10 into 0.1: the version must be the string pyproject.toml holds
    assert isinstance(cff["version"], str) and cff["version"] == _pyproject()["project"]["version"]
    assert cff["message"].strip()
    assert cff["authors"] == [{"name": "The semsight-bench authors"}]


def test_citation_cff_cites_the_semsight_paper():
    works = list(_citation().get("references", []))
    preferred = _citation().get("preferred-citation")
    works += [preferred] if preferred else []
    paper = [w for w in works if w["title"].startswith("SemSight:")]
    assert len(paper) == 1, "CITATION.cff must cite the SemSight paper once"
    (paper,) = paper
    assert paper["title"] == ("SemSight: Probabilistic Bird's-Eye-View Prediction of Multi-Level Scene "
                              "Semantics for Navigation")
    names = [(a["given-names"], a["family-names"]) for a in paper["authors"]]
    assert names == [("Jiaxuan", "He"), ("Jiamei", "Ren"), ("Chongshang", "Yan"), ("Wenjie", "Song")]
    assert paper["type"] and "doi" not in paper  # no DOI is known: none may be made up


def test_changelog_has_unreleased_and_this_version():
    text = (ROOT / "CHANGELOG.md").read_text()
    headings = re.findall(r"^## \[([^\]]+)\]", text, flags=re.M)
    assert headings[:2] == ["Unreleased", _pyproject()["project"]["version"]]
    assert "CHANGELOG.md" in (ROOT / "README.md").read_text()
