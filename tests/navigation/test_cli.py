"""`semsight-bench navigate` end to end on a tiny generated dataset, and its bad-input messages."""

from __future__ import annotations

import json

import pytest

from semsight_bench.cli import main
from semsight_bench.navigation.records import read_results


def test_navigate_end_to_end(navigation_dataset, tmp_path, capsys):
    out = tmp_path / "res" / "nav.json"
    rc = main(["navigate", "--data", str(navigation_dataset), "--split", "test", "--episodes", "4",
               "--policies", "frontier,semsight,oracle", "--model", "CopyObserved", "--out", str(out),
               "--max-steps", "120", "--render", "2", "--device", "cpu", "--batch-size", "2"])
    assert rc == 0
    text = capsys.readouterr().out
    for word in ("frontier", "semsight", "oracle", "Steps", "SPL", "semsight - frontier"):
        assert word in text
    res = read_results(out)
    assert len(res.episodes) == 4
    assert {r.policy for r in res.records} == {"frontier", "semsight", "oracle"}
    assert len(res.records) == 12
    raw = json.loads(out.read_text())
    assert set(raw) >= {"episodes", "records", "summary", "config"}
    assert raw["config"]["model"] == "CopyObserved"
    assert raw["summary"]["policies"]["oracle"]["overall"]["spl"]["mean"] == pytest.approx(1.0)
    pngs = sorted(out.parent.glob("nav_episode*.png"))
    assert len(pngs) == 2
    # the same episode list again, from the result file: identical frontier records
    out2 = tmp_path / "again.json"
    assert main(["navigate", "--data", str(navigation_dataset), "--episodes-file", str(out), "--policies",
                 "frontier", "--out", str(out2), "--max-steps", "120"]) == 0
    again = read_results(out2)
    assert again.records == [r for r in res.records if r.policy == "frontier"]


def test_navigate_with_frequency_prior_fitted_on_train(navigation_dataset, tmp_path):
    out = tmp_path / "fp.json"
    assert main(["navigate", "--data", str(navigation_dataset), "--episodes", "2", "--policies", "semsight",
                 "--model", "FrequencyPrior", "--out", str(out), "--max-steps", "60"]) == 0
    assert all(r.predictions > 0 for r in read_results(out).records)


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--data", "/nonexistent/dir"], "directory not found"),
        (["--policies", "frontier,wander"], "unknown policy 'wander'"),
        (["--policies", "semsight"], "needs a predictor"),
        (["--episodes", "0"], "--episodes: must be an integer >= 1"),
        (["--policies", "semsight", "--model", "UNet"], "needs its trained weights"),
        (["--policies", "semsight", "--model", "NoSuchNet"], "unknown predictor 'NoSuchNet'"),
        (["--policies", "semsight", "--ckpt", "/nonexistent.ckpt"], "checkpoint not found"),
    ],
)
def test_navigate_bad_input(navigation_dataset, tmp_path, capsys, extra, message):
    args = ["navigate", "--data", str(navigation_dataset), "--episodes", "2", "--policies", "frontier",
            "--out", str(tmp_path / "x.json")]
    for i in range(0, len(extra), 2):
        if extra[i] in args:
            args[args.index(extra[i]) + 1] = extra[i + 1]
        else:
            args += extra[i : i + 2]
    assert main(args) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.json").exists()
