"""Ray-cast sensor on hand-made maps: walls block (and are seen), doors do not, FOV/heading, range."""

import math

import numpy as np
import pytest

from semsight_bench import semantics as sem
from semsight_bench.sim.sensor import RaySensor, blocking_u8, num_rays, ray_cells, ray_tree


def _grid(n=41, fill=sem.LIVING_ROOM):
    return np.full((n, n), fill, np.uint8)


def _sense(labels, pos, **kw):
    heading = kw.pop("heading", 0.0)
    sensor = RaySensor(kw.pop("range_px", 30.0), **kw)
    explored = np.zeros(labels.shape, bool)
    res = sensor.sense(blocking_u8(labels), explored, pos, heading)
    return explored, res


def test_wall_blocks_and_wall_cell_is_seen():
    lab = _grid()
    lab[:, 25] = sem.WALL
    seen, _ = _sense(lab, (20.0, 10.0))
    assert seen[20, 25] and seen[5:36, 25].all()  # the wall cells themselves are seen
    assert not seen[:, 26:].any()  # nothing behind the wall
    assert seen[20, 10:25].all()


def test_door_does_not_block():
    lab = _grid()
    lab[:, 25] = sem.WALL
    lab[17:24, 25] = sem.DOORWAY
    seen, _ = _sense(lab, (20.0, 10.0))
    assert seen[17:24, 25].all() and seen[20, 26:40].all()  # straight through the door
    assert not seen[0:3, 30:].any()  # but not round the wall far above the door


def test_diagonal_wall_is_not_leaked():
    lab = _grid()
    for i in range(41):
        lab[i, 40 - i] = sem.WALL  # an anti-diagonal wall, 8-connected only
    seen, _ = _sense(lab, (10.0, 10.0), range_px=60.0, resolution_deg=0.25)
    r, c = np.nonzero(seen)
    assert (r + c <= 40).all()


def test_fov_and_heading_limit():
    lab = _grid(61)
    seen_e, _ = _sense(lab, (30.0, 30.0), fov_deg=90.0, heading=0.0)  # facing +col
    assert seen_e[30, 31:55].all() and not seen_e[30, :29].any() and not seen_e[5:25, 30].any()
    seen_s, _ = _sense(lab, (30.0, 30.0), fov_deg=90.0, heading=math.pi / 2)  # facing +row
    assert seen_s[31:55, 30].all() and not seen_s[30, 33:].any()  # the 45 deg edge ray grazes (30, 31)
    full, _ = _sense(lab, (30.0, 30.0))
    assert full.sum() > 3 * seen_e.sum()


def test_range_limit():
    lab = _grid(81)
    seen, _ = _sense(lab, (40.0, 40.0), range_px=20.0, resolution_deg=0.5)
    rr, cc = np.nonzero(seen)
    d = np.hypot(rr - 40, cc - 40)
    assert d.max() <= 20.0 + math.sqrt(2) / 2 + 1e-9  # entry distance <= range
    yy, xx = np.mgrid[:81, :81]
    assert seen[np.hypot(yy - 40, xx - 40) <= 19.0].all()  # dense rays: the disk is covered


def test_returns_only_new_cells():
    lab = _grid()
    sensor = RaySensor(15.0)
    blk, seen = blocking_u8(lab), np.zeros(lab.shape, bool)
    first = sensor.sense(blk, seen, (20.0, 20.0))
    assert first.count == seen.sum() and len(set(first.new_cells.tolist())) == first.count
    again = sensor.sense(blk, seen, (20.0, 20.0))
    assert again.count == 0
    moved = sensor.sense(blk, seen, (20.0, 24.0))
    assert moved.count > 0 and seen.sum() == first.count + moved.count


def test_edges_of_grid_are_safe():
    lab = _grid(20)
    seen, _ = _sense(lab, (0.0, 0.0), range_px=50.0)
    assert seen.all()


def test_drop_noise_is_seeded_and_off_by_default():
    lab = _grid(61)
    blk = blocking_u8(lab)
    noisy = RaySensor(25.0, drop=0.5)
    a, b = np.zeros(lab.shape, bool), np.zeros(lab.shape, bool)
    noisy.sense(blk, a, (30.0, 30.0), rng=np.random.default_rng(3))
    noisy.sense(blk, b, (30.0, 30.0), rng=np.random.default_rng(3))
    clean, _ = _sense(lab, (30.0, 30.0), range_px=25.0)
    assert np.array_equal(a, b) and a.sum() < clean.sum() and not (a & ~clean).any()
    with pytest.raises(ValueError, match="rng"):
        noisy.sense(blk, a, (30.0, 30.0))


def test_ray_tables():
    assert num_rays(0.7) == 515 and num_rays(1.0) == 360
    cells = ray_cells(0.0, 5.0)
    assert cells == [(0, 1), (0, 2), (0, 3), (0, 4), (0, 5)]
    diag = ray_cells(math.pi / 4, 2.0)  # through lattice corners: both side cells first
    assert diag[:3] == [(0, 1), (1, 0), (1, 1)]
    tree = ray_tree(10.0, 5.0)
    assert tree.skip[0] == tree.num_nodes and (tree.skip > np.arange(tree.num_nodes)).all()


def test_bad_inputs():
    with pytest.raises(ValueError, match="range_px"):
        RaySensor(0.0)
    with pytest.raises(ValueError, match="fov_deg"):
        RaySensor(10.0, fov_deg=400.0)
    with pytest.raises(ValueError, match="blocking"):
        RaySensor(10.0).sense(np.zeros((5, 5), bool), np.zeros((5, 5), bool), (2.0, 2.0))
