"""README.md is a front page: short, its links resolve, and CI installs and tests exactly as it says."""

import re

from tests.helpers import ROOT


def _bash_blocks(text: str) -> list[str]:
    return re.findall(r"```bash\n(.*?)```", text, flags=re.S)


def test_readme_is_a_short_front_page():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 200


def test_readme_links_resolve():
    text = (ROOT / "README.md").read_text()
    links = re.findall(r"\]\(([^)#]+)\)", text)
    assert links
    missing = [link for link in links if not link.startswith("http") and not (ROOT / link).exists()]
    assert not missing, f"README links to missing files: {missing}"


def test_ci_installs_and_tests_as_the_readme_says():
    blocks = _bash_blocks((ROOT / "README.md").read_text())
    installs = [line.strip() for line in blocks[0].splitlines() if line.strip().startswith("pip install")]
    assert installs, "the README's first bash block must install the project"
    assert blocks[1].strip() == "python -m pytest"
    ci = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    for step in installs:  # CI may add -q, nothing else
        assert any(line.replace(" -q", "") == step for line in ci), f".ci/run does not run {step!r}"
    assert ci[-1] == "python -m pytest"
    assert any("venv" in line for line in ci), ".ci/run must build a fresh virtual environment"
    assert (ROOT / "configs" / "benchmark" / "quick.yaml").is_file()
    assert (ROOT / "tested-versions.txt").is_file()
