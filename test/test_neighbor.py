"""Neighbour list: complete against brute force, thread-count independent, sorted in cells."""
import numba
import numpy as np
from scipy.spatial import cKDTree

from screw_vehicle_sim.dem.neighbor import build_half_list, cell_order
from screw_vehicle_sim.dem.simulation import DemSimulation, box_planes

from .helpers import params, spheres, table


def _random_cloud(n=3000, seed=0):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 0.03, (n, 3))
    radii = rng.uniform(0.8e-3, 1.2e-3, n)
    return pos, radii


def test_half_list_equals_brute_force_pairs():
    pos, radii = _random_cloud()
    skin = 3e-4
    start, pair_j, trans_start, trans_pair = build_half_list(pos, radii, np.arange(len(pos)), skin)
    got = {(i, int(j)) for i in range(len(pos)) for j in pair_j[start[i]:start[i + 1]]}
    tree = cKDTree(pos)
    want = set()
    for i, j in tree.query_pairs(2 * radii.max() + skin):
        if np.linalg.norm(pos[i] - pos[j]) < radii[i] + radii[j] + skin:
            want.add((min(i, j), max(i, j)))
    assert got == want
    # the transpose lists each pair once, under its second member
    assert sorted(trans_pair.tolist()) == list(range(len(pair_j)))
    for j in range(len(pos)):
        assert np.all(pair_j[trans_pair[trans_start[j]:trans_start[j + 1]]] == j)


def test_members_of_one_body_are_never_paired():
    pos, radii = _random_cloud(500)
    body = np.arange(500) // 2  # pairs of elements form bodies
    start, pair_j, *_ = build_half_list(pos, radii, body, 1e-3)
    i = np.repeat(np.arange(500), np.diff(start))
    assert np.all(body[i] != body[pair_j])


def test_cell_order_makes_neighbours_close_in_memory():
    pos, radii = _random_cloud()
    cell = 2 * radii.max() + 3e-4
    before = build_half_list(pos, radii, np.arange(len(pos)), 3e-4)
    order = cell_order(pos, cell)
    after = build_half_list(pos[order], radii[order], np.arange(len(pos)), 3e-4)
    span = lambda lst: np.mean(np.abs(lst[1] - np.repeat(np.arange(len(pos)), np.diff(lst[0]))))  # noqa: E731
    assert span(after) < 0.1 * span(before)


def _run(threads):
    rng = np.random.default_rng(5)
    g = np.stack(np.meshgrid(np.arange(10), np.arange(10), np.arange(6), indexing="ij"), -1).reshape(-1, 3)
    p = spheres((g + 0.5) * 2.2e-3 + rng.uniform(-1e-4, 1e-4, g.shape), velocities=rng.normal(0, 0.1, g.shape))
    sim = DemSimulation(p, table(restitution=0.5, friction=0.3, rolling=0.01), params(gravity=(0, 0, -9.81), threads=threads),
                        planes=box_planes((0, 0, 0), (0.022, 0.022, 1), 1))
    sim.step(3000)
    assert numba.get_num_threads() == numba.config.NUMBA_NUM_THREADS  # the setting does not leak
    return sim


def test_one_and_two_threads_give_identical_trajectories():
    assert numba.config.NUMBA_NUM_THREADS >= 2, "this machine offers one thread only"
    one = _run(1)
    two = _run(2)
    assert one.n_rebuilds > 1  # the list was rebuilt (and particles re-sorted) on the way
    for name in ("x", "v", "w", "f", "t", "ids"):
        assert np.array_equal(getattr(one.particles, name), getattr(two.particles, name)), name
    assert np.array_equal(one.pair_hist, two.pair_hist)
