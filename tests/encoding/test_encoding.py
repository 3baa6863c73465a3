"""The 14-channel encoding and the query rules on hand-made episodes."""

import numpy as np
import pytest

from semsight_bench import encoding as enc
from semsight_bench import semantics as sem


def _episode():
    """A 16x16 room: walls on the border, a kitchen on the right half, a doorway cell."""
    labels = np.full((16, 16), sem.BEDROOM, np.uint8)
    labels[:, 8:] = sem.KITCHEN
    labels[0, :] = labels[-1, :] = labels[:, 0] = labels[:, -1] = sem.WALL
    labels[5, 0] = sem.DOORWAY
    path = np.array([[2.0, 2.0], [2.0, 6.0], [5.0, 6.0], [5.0, 6.0]], np.float32)
    explored = np.zeros((16, 16), bool)
    explored[:9, :9] = True
    return labels, path, explored


def test_channel_order_and_values_on_hand_made_episode():
    labels, path, explored = _episode()
    x = enc.encode_input(labels, path, 2, explored)
    assert x.shape == (14, 16, 16) and x.dtype == np.float32
    assert set(np.unique(x)) <= {0.0, 1.0}
    rr, cc = np.mgrid[:16, :16]
    disk = (np.abs(rr - 5) + np.abs(cc - 6)) <= 2  # cv2 radius-2 filled disk, 8-connected
    np.testing.assert_array_equal(x[0], disk.astype(np.float32))
    traj = np.zeros((16, 16), np.float32)
    traj[2, 2:7] = 1
    traj[2:6, 6] = 1
    np.testing.assert_array_equal(x[1], traj)
    np.testing.assert_array_equal(x[2], (explored & (labels == sem.WALL)).astype(np.float32))
    np.testing.assert_array_equal(x[3], explored.astype(np.float32))
    for c in range(sem.NUM_CLASSES):
        np.testing.assert_array_equal(x[4 + c], ((labels == c) & explored).astype(np.float32),
                                      err_msg=sem.CLASS_NAMES[c])
    assert x[4 + sem.DOORWAY, 5, 0] == 1 and x[4 + sem.KITCHEN, 4, 8] == 1 and x[4 + sem.KITCHEN, 4, 9] == 0
    np.testing.assert_array_equal(x[4:].sum(0), x[3])


def test_step_zero_and_rounding_half_up():
    labels, path, explored = _episode()
    x = enc.encode_input(labels, path, 0, explored)
    assert x[1].sum() == 1 and x[1, 2, 2] == 1  # a single pose is one trajectory pixel
    p = np.array([[2.5, 3.5]], np.float32)
    x = enc.encode_input(labels, p, 0, explored)
    assert x[0, 3, 4] == 1 and x[1, 3, 4] == 1  # 2.5 -> 3, 3.5 -> 4 (round half up)


def test_encode_input_is_deterministic_and_writes_into_out():
    labels, path, explored = _episode()
    out = np.full((14, 16, 16), 7.0, np.float32)
    x = enc.encode_input(labels, path, 3, explored, out=out)
    assert x is out
    np.testing.assert_array_equal(x, enc.encode_input(labels, path, 3, explored))


def test_encode_input_rejects_bad_inputs():
    labels, path, explored = _episode()
    with pytest.raises(ValueError, match="labels"):
        enc.encode_input(labels.astype(np.int32), path, 0, explored)
    with pytest.raises(ValueError, match="explored shape"):
        enc.encode_input(labels, path, 0, explored[:5])
    with pytest.raises(ValueError, match="step 9"):
        enc.encode_input(labels, path, 9, explored)
    with pytest.raises(ValueError, match="out must be"):
        enc.encode_input(labels, path, 0, explored, out=np.zeros((13, 16, 16), np.float32))


def test_sample_query_prefers_classes_with_unexplored_area():
    labels, _, explored = _episode()
    # bedroom (left) is fully explored except the bottom rows, kitchen mostly unexplored
    rng = np.random.default_rng(0)
    full = explored | (labels == sem.BEDROOM)
    draws = {enc.sample_query(labels, full, rng) for _ in range(50)}
    assert draws == {sem.KITCHEN}
    draws = {enc.sample_query(labels, explored, rng) for _ in range(200)}
    assert draws == {sem.BEDROOM, sem.KITCHEN}
    everything = np.ones_like(explored)
    draws = {enc.sample_query(labels, everything, rng) for _ in range(200)}
    assert draws == {sem.BEDROOM, sem.KITCHEN}  # fallback: any present room class
    no_rooms = np.full((4, 4), sem.OUTSIDE, np.uint8)
    assert enc.sample_query(no_rooms, np.zeros((4, 4), bool), rng) == sem.LIVING_ROOM


def test_eval_query_is_deterministic_and_cycles():
    labels, _, explored = _episode()
    qs = [enc.eval_query(labels, explored, "procedural-000003", f) for f in range(4)]
    assert qs == [enc.eval_query(labels, explored, "procedural-000003", f) for f in range(4)]
    assert set(qs) == {sem.BEDROOM, sem.KITCHEN} and qs[0] != qs[1]


def test_class_counts():
    labels, _, explored = _episode()
    counts = enc.class_counts(labels, explored)
    np.testing.assert_array_equal(counts[0], np.bincount(labels.ravel(), minlength=10))
    np.testing.assert_array_equal(counts[1], np.bincount(labels[~explored], minlength=10))


def test_packed_state_encodes_like_encode_input():
    labels, path, explored = _episode()
    for step in range(4):
        robot, traj = enc.rasterise_pose(path, step, labels.shape)
        packed = enc.pack_state(labels, explored, robot, traj)
        assert packed.dtype == np.uint8 and (packed & enc.LABEL_MASK == labels).all()
        np.testing.assert_array_equal(enc.encode_packed(packed),
                                      enc.encode_input(labels, path, step, explored))


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_pooled_encoding_equals_average_pooling_of_the_full_input(k):
    import torch
    import torch.nn.functional as F

    rng = np.random.default_rng(k)
    size = 12 * k
    labels = rng.integers(0, 11, (size, size))  # 10: an invalid code, in neither kernel's one-hot
    packed = (labels | rng.integers(0, 8, (size, size)) << 4).astype(np.uint8)
    full = torch.from_numpy(enc.encode_packed(packed))
    pooled = enc.encode_packed_pooled(packed, k)
    assert pooled.shape == (enc.NUM_CHANNELS, 12, 12) and pooled.dtype == np.float32
    assert torch.equal(torch.from_numpy(pooled), F.avg_pool2d(full[None], k)[0])


def test_pooled_encoding_refuses_a_pooling_that_does_not_divide_the_plane():
    with pytest.raises(ValueError, match="divide"):
        enc.encode_packed_pooled(np.zeros((10, 10), np.uint8), 4)
    with pytest.raises(ValueError, match="uint8"):
        enc.encode_packed_pooled(np.zeros((8, 8), np.int32), 2)


def test_pooled_encoding_and_cell_counts_refuse_a_wrong_out_buffer():
    """The compiled writers have no bounds checks: a buffer of the wrong shape is refused before them."""
    packed = np.zeros((8, 8), np.uint8)
    with pytest.raises(ValueError, match="out must be"):
        enc.encode_packed_pooled(packed, 2, np.empty((14, 8, 8), np.float32))
    with pytest.raises(ValueError, match="out must be"):
        enc.cell_class_counts(packed, 2, np.empty((2, 10, 8, 8), np.float32))
    with pytest.raises(ValueError, match="cell size 3"):
        enc.cell_class_counts(packed, 3)
    assert enc.cell_class_counts(packed, 2).sum() == 64  # every pixel counted once
