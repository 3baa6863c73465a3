import numpy as np
import pytest

from semsight_bench import semantics as sem


def test_channel_order_matches_the_readme():
    assert sem.CLASS_NAMES == ("bedroom", "living_room", "kitchen", "bathroom", "balcony", "storage",
                               "doorway", "wall", "entrance_door", "outside")
    assert sem.ROOM_CLASSES == (0, 1, 2, 3, 4, 5)


@pytest.mark.parametrize(
    "code,channel",
    [(0, 1), (1, 0), (2, 2), (3, 3), (4, 1), (5, 0), (6, 0), (7, 0), (8, 0), (9, 4), (10, 1), (11, 5),
     (12, 5), (13, 9), (14, 7), (15, 8), (16, 7), (17, 6)],
)
def test_rplan_mapping(code, channel):
    assert sem.rplan_to_channels(np.array([code]))[0] == channel


def test_rplan_mapping_rejects_unknown_codes():
    with pytest.raises(ValueError, match="outside 0-17"):
        sem.rplan_to_channels(np.array([0, 18]))


def test_traversability():
    labels = np.arange(10, dtype=np.uint8)
    assert sem.traversable_mask(labels).tolist() == [True] * 7 + [False, True, False]


def test_one_hot_and_colorize():
    labels = np.array([[0, 9], [7, 3]], dtype=np.uint8)
    oh = sem.one_hot(labels)
    assert oh.shape == (10, 2, 2) and oh.sum(0).min() == 1 and oh[9, 0, 1] == 1
    rgb = sem.colorize(labels, unknown=np.array([[False, True], [False, False]]))
    assert rgb.shape == (2, 2, 3) and tuple(rgb[0, 1]) == (120, 120, 120)
    assert len({tuple(c) for c in sem.PALETTE}) == sem.NUM_CLASSES

