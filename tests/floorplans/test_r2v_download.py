"""`semsight-bench download r2v`: finding the plans, verification, atomic output; never uses the network."""

from __future__ import annotations

import hashlib
import json
import shutil
import socket
import urllib.error
import zipfile
from pathlib import Path

import pytest

from semsight_bench.cli import main
from semsight_bench.errors import UserError
from semsight_bench.floorplans import r2v_download as dl

TOP = f"FloorplanTransformation-{dl.COMMIT}/"
FAKE = ["00/02/09a30b61b563f93faf6a6466ffab/0001.txt", "00/0b/0513fae730eaf65b98f9580d024d/0001.txt",
        "09/cc/3f5dccf70833c7e982a79928a21f/0002.txt"]


def _archive(path: Path, plans: dict[str, bytes], prefix: str = TOP + dl.FOLDER + "/") -> Path:
    """A zip laid out like the repository archive, with macOS and repository clutter around the plans."""
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr(TOP + "README.md", "# Raster-to-Vector\n")
        zf.writestr(TOP + "LICENSE", "MIT License\n")
        zf.writestr(prefix + "00/.DS_Store", b"\x00\x01junk")
        zf.writestr("__MACOSX/" + prefix + "00/02/09a30b61b563f93faf6a6466ffab/._0001.txt", b"junk")
        for rel, data in plans.items():
            zf.writestr(prefix + rel, data)
    return path


def _leftovers(parent: Path, keep: set[str]) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name not in keep)


def test_listing_digest_is_sorted_path_tab_sha_lines():
    want = hashlib.sha256(b"a/y.txt\t1\nb/x.txt\t2\n").hexdigest()
    assert dl.listing_digest({"b/x.txt": "2", "a/y.txt": "1"}) == want


@pytest.mark.parametrize("names,root", [
    ([TOP + "data/floorplan_representation/" + f for f in FAKE] + [TOP + "README.md"],
     TOP + "data/floorplan_representation"),                                      # repository archive
    (["floorplan_representation/" + f for f in FAKE], "floorplan_representation"),  # zip of the folder
    (FAKE + ["README.md", "LICENSE", "00/.DS_Store"], ""),                          # the plan files
    ([TOP + "data/floorplan_representation/" + f for f in FAKE]
     + ["__MACOSX/" + TOP + "data/floorplan_representation/" + FAKE[0]]
     + ["copy/" + FAKE[0]], TOP + "data/floorplan_representation"),               # junk and a stray copy
])
def test_plan_root_is_found_in_every_layout(names, root):
    found, members = dl.plan_root(names, "x")
    assert found == root and sorted(members) == sorted(FAKE)


def test_plan_root_errors_are_one_line():
    with pytest.raises(UserError, match="no R2V plan files"):
        dl.plan_root(["README.md", "a/b.txt"], "x.zip")
    with pytest.raises(UserError, match="several folders"):
        dl.plan_root(["a/" + FAKE[0], "b/" + FAKE[1]], "x.zip")


def test_count_mismatch_is_clear_and_leaves_nothing(tmp_path, capsys):
    plans = {rel: f"0\t0\t1\t1\twall\t1\t1\t\n{k}".encode() for k, rel in enumerate(FAKE)}
    src = _archive(tmp_path / "r2v.zip", plans)
    out = tmp_path / "data" / "r2v"
    assert main(["download", "r2v", "--from", str(src), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("semsight-bench: error: ") and err.count("\n") == 1
    assert "3 plan files, expected 1,279" in err and str(src) in err
    assert not out.exists() and _leftovers(out.parent, set()) == []  # no --out, no temporary sibling
    assert _leftovers(tmp_path, {"r2v.zip", "data"}) == []


def test_bad_sources_and_busy_out_are_refused(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["download", "r2v", "--from", str(tmp_path / "missing.zip"), "--out", str(out)]) == 2
    assert "missing.zip: not found" in capsys.readouterr().err
    (tmp_path / "notzip.zip").write_text("hello")
    assert main(["download", "r2v", "--from", str(tmp_path / "notzip.zip"), "--out", str(out)]) == 2
    assert "not a zip archive" in capsys.readouterr().err and not out.exists()
    out.mkdir()
    (out / "mine.txt").write_text("keep me")
    assert main(["download", "r2v", "--from", str(tmp_path / "notzip.zip"), "--out", str(out)]) == 2
    assert "not empty and not a verified R2V copy" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["mine.txt"] and (out / "mine.txt").read_text() == "keep me"


def test_no_network_is_one_clear_line(tmp_path, capsys, monkeypatch):
    def offline(url, timeout):
        raise urllib.error.URLError(socket.gaierror(-3, "Temporary failure in name resolution"))

    monkeypatch.setattr(dl.urllib.request, "urlopen", offline)
    out = tmp_path / "r2v"
    assert main(["download", "r2v", "--out", str(out), "--timeout", "1"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0] == f"downloading {dl.ARCHIVE_URL}" and len(err) == 2
    assert err[1].startswith("semsight-bench: error: ")
    assert "cannot reach codeload.github.com (" in err[1] and "name resolution" in err[1]
    assert f"fetch {dl.ARCHIVE_URL} another way and pass it with --from FILE.zip" in err[1]
    assert list(tmp_path.iterdir()) == []


def test_download_path_offline_http_error_and_archive(tmp_path, capsys, monkeypatch):
    def not_found(url, timeout):
        raise urllib.error.HTTPError(url, 404, "Not Found", None, None)

    monkeypatch.setattr(dl.urllib.request, "urlopen", not_found)
    assert main(["download", "r2v", "--out", str(tmp_path / "r2v")]) == 2
    assert "codeload.github.com answered HTTP 404 Not Found" in capsys.readouterr().err
    archive = _archive(tmp_path / "served.zip", {rel: b"0\t0\t1\t1\twall\t1\t1\t\n" for rel in FAKE})
    seen = []

    def serve(url, timeout):
        seen.append((url, timeout))
        return open(archive, "rb")  # a context manager with .read(n), like the HTTP response

    monkeypatch.setattr(dl.urllib.request, "urlopen", serve)
    assert main(["download", "r2v", "--out", str(tmp_path / "r2v"), "--timeout", "7"]) == 2
    assert seen == [(dl.ARCHIVE_URL, 7.0)]
    assert f"{dl.ARCHIVE_URL}: 3 plan files, expected 1,279" in capsys.readouterr().err
    assert _leftovers(tmp_path, {"served.zip"}) == []


def test_pinned_constants_agree():
    repo = "art-programmer/FloorplanTransformation"
    assert dl.ARCHIVE_URL == f"https://codeload.github.com/{repo}/zip/{dl.COMMIT}" and dl.REPOSITORY == repo
    assert len(dl.COMMIT) == 40 and len(dl.LISTING_SHA256) == 64 and dl.PLAN_COUNT == 1279


# ------------------------------------------------------------------------- with the real annotations
def test_real_copy_from_archive_zip_verifies_and_feeds_generate(r2v_real_dir, tmp_path, capsys):
    from semsight_bench.dataset import format as fmt
    from semsight_bench.dataset.generate import GenerateConfig, generate_dataset
    from semsight_bench.floorplans.r2v import iter_r2v, list_r2v_files
    from semsight_bench.sim import SimConfig

    plans = {p.relative_to(r2v_real_dir).as_posix(): p.read_bytes() for p in r2v_real_dir.rglob("*.txt")}
    src = _archive(tmp_path / "archive.zip", plans)
    out = tmp_path / "r2v"
    assert main(["download", "r2v", "--from", str(src), "--out", str(out)]) == 0
    assert "1,279 R2V plans, verified" in capsys.readouterr().out
    hashes = dl.folder_hashes(out)
    assert len(hashes) == 1279 and dl.listing_digest(hashes) == dl.LISTING_SHA256
    assert [p.name for p in out.iterdir() if p.is_file()] == [dl.SOURCE_NAME]  # no README, LICENSE, .DS_Store
    record = json.loads((out / dl.SOURCE_NAME).read_text())
    assert (record["commit"], record["count"], record["digest"]) == (dl.COMMIT, 1279, dl.LISTING_SHA256)
    assert record["url"] == dl.ARCHIVE_URL and dl.is_verified_copy(out)
    assert _leftovers(tmp_path, {"archive.zip", "r2v"}) == []
    # a second run finds the verified copy and changes nothing
    assert main(["download", "r2v", "--from", str(src), "--out", str(out)]) == 0
    assert "already holds the verified R2V copy" in capsys.readouterr().out

    # the folder is what `generate --source r2v` reads: a few layouts, small episodes
    first = list_r2v_files(out)[:10]
    good = [str(p.resolve()) for p, r in iter_r2v(out, first) if not isinstance(r, str)][:3]
    sim = SimConfig(max_steps=12, frame_every=4, num_frames=3).to_dict()
    cfg = GenerateConfig(source="r2v", layouts=len(good), seed=0, layouts_per_shard=3, sim=sim,
                         r2v_dir=str(out.resolve()), r2v_files=tuple(good))
    generate_dataset(cfg, tmp_path / "ds", workers=1, progress=False)
    man = fmt.load_manifest(tmp_path / "ds")
    assert sum(s.layouts for s in man.shards) == len(good) == 3


def test_real_copy_from_folder_and_a_changed_byte(r2v_real_dir, tmp_path, capsys):
    out = tmp_path / "from-dir"
    out.mkdir()  # an empty --out is fine
    # the development copy: a folder of the plan files, its README.md and LICENSE ignored
    assert main(["download", "r2v", "--from", str(r2v_real_dir), "--out", str(out)]) == 0
    assert dl.is_verified_copy(out)
    capsys.readouterr()
    bad = tmp_path / "bad"
    shutil.copytree(out, bad / "data" / "floorplan_representation")  # laid out like a checkout
    (bad / "data" / "floorplan_representation" / dl.SOURCE_NAME).unlink()
    victim = next((bad / "data" / "floorplan_representation").rglob("*.txt"))
    victim.write_bytes(victim.read_bytes() + b"\n")
    assert main(["download", "r2v", "--from", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "differ from the R2V annotations at commit" in capsys.readouterr().err
    assert not (tmp_path / "o").exists() and _leftovers(tmp_path, {"from-dir", "bad"}) == []
