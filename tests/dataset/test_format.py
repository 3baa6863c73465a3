import json

import numpy as np
import pytest

from semsight_bench.dataset import format as fmt


def _shard(n=2, f=3, s=5, h=16, w=20) -> fmt.ShardData:
    rng = np.random.default_rng(0)
    explored = rng.random((n, f, h, w)) > 0.5
    return fmt.ShardData(
        labels=rng.integers(0, 10, (n, h, w), dtype=np.uint8),
        path=rng.random((n, s + 1, 2), dtype=np.float32),
        frame_steps=np.tile(np.arange(1, f + 1, dtype=np.int16), (n, 1)),
        explored=fmt.pack_explored(explored),
        layout_ids=np.array([f"plan{i}" for i in range(n)]),
        seeds=np.arange(n, dtype=np.int64),
    )


def test_shard_roundtrip_and_checksum(tmp_path):
    data = _shard()
    sha = fmt.write_shard(tmp_path / "a.npz", data)
    assert sha == fmt.sha256_file(tmp_path / "a.npz")
    back = fmt.read_shard(tmp_path / "a.npz", sha256=sha)
    for k, v in data.arrays().items():
        np.testing.assert_array_equal(back.arrays()[k], v)
    assert back.explored_frame(1, 2).shape == (16, 20)


def test_shard_bytes_are_deterministic(tmp_path):
    a = fmt.write_shard(tmp_path / "a.npz", _shard())
    b = fmt.write_shard(tmp_path / "b.npz", _shard())
    assert a == b and (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()


def test_truncated_shard_is_reported(tmp_path):
    fmt.write_shard(tmp_path / "a.npz", _shard())
    raw = (tmp_path / "a.npz").read_bytes()
    (tmp_path / "a.npz").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(fmt.DatasetFormatError, match=r"a\.npz.*(truncated|unreadable)"):
        fmt.read_shard(tmp_path / "a.npz")


def test_checksum_mismatch_is_reported(tmp_path):
    fmt.write_shard(tmp_path / "a.npz", _shard())
    with pytest.raises(fmt.DatasetFormatError, match="checksum mismatch"):
        fmt.read_shard(tmp_path / "a.npz", sha256="0" * 64)


def test_bad_arrays_are_rejected(tmp_path):
    data = _shard()
    data.path = data.path.astype(np.float64)
    with pytest.raises(fmt.DatasetFormatError, match="'path' has dtype float64"):
        fmt.write_shard(tmp_path / "a.npz", data)
    assert not (tmp_path / "a.npz").exists()


def test_manifest_roundtrip_and_errors(tmp_path):
    with pytest.raises(fmt.DatasetFormatError, match="manifest not found"):
        fmt.load_manifest(tmp_path)
    man = fmt.Manifest(config={"seed": 0}, shards=[fmt.ShardInfo("s.npz", "train", 2, "ab")],
                       class_frequencies=[0.1] * 10)
    fmt.write_manifest(tmp_path, man)
    back = fmt.load_manifest(tmp_path)
    assert back.shards == man.shards and back.config == {"seed": 0}
    raw = json.loads((tmp_path / "manifest.json").read_text())
    raw["version"] = 99
    (tmp_path / "manifest.json").write_text(json.dumps(raw))
    with pytest.raises(fmt.DatasetFormatError, match="'version' is 99"):
        fmt.load_manifest(tmp_path)
    (tmp_path / "manifest.json").write_text("{not json")
    with pytest.raises(fmt.DatasetFormatError, match="not valid JSON"):
        fmt.load_manifest(tmp_path)


@pytest.mark.parametrize("entry", [{"file": "s.npz", "split": "train", "layouts": 2},
                                   {"file": "s.npz", "split": "train", "layouts": 2, "note": "extra key"}])
def test_manifest_shard_entry_missing_a_field_is_named(tmp_path, entry):
    """A shard entry without sha256 is refused by name, also when it carries an extra key."""
    man = fmt.Manifest(config={"seed": 0}, shards=[fmt.ShardInfo("s.npz", "train", 2, "ab")],
                       class_frequencies=[0.1] * 10)
    fmt.write_manifest(tmp_path, man)
    raw = json.loads((tmp_path / "manifest.json").read_text())
    raw["shards"] = [entry]
    (tmp_path / "manifest.json").write_text(json.dumps(raw))
    with pytest.raises(fmt.DatasetFormatError, match=r"shards\[0\] must have file, split, layouts, sha256"):
        fmt.load_manifest(tmp_path)
