"""Checkpoint and restart continue the same trajectory, springs included."""
import numpy as np
import pytest

from screw_vehicle_sim.dem.mesh import MeshBody, box_mesh
from screw_vehicle_sim.dem.simulation import DemSimulation, box_planes
from screw_vehicle_sim.dem.state_io import load_checkpoint, save_checkpoint
from screw_vehicle_sim.errors import StateFileError

from .helpers import params, spheres, table


def _pile(n=200, seed=3):
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(np.arange(8), np.arange(5), np.arange(5), indexing="ij"), -1).reshape(-1, 3)[:n]
    pos = (g + 0.5) * 2.3e-3 + rng.uniform(-1e-4, 1e-4, (n, 3))
    p = spheres(pos, velocities=rng.normal(0, 0.05, (n, 3)))
    t = table(restitution=0.6, friction=0.4, rolling=0.05)
    paddle = MeshBody(box_mesh((4e-3, 4e-3, 4e-3)), material=1, position=np.array([9e-3, 6e-3, 4e-3]),
                      angular_velocity=np.array([0.0, 0.0, 30.0]), velocity=np.array([0.0, 0.0, -0.05]))
    sim = DemSimulation(p, t, params(gravity=(0, 0, -9.81)), planes=box_planes((0, 0, 0), (0.019, 0.012, 1), 1),
                        meshes=[paddle])
    return sim


def _state(sim):
    p = sim.particles
    return [p.x, p.v, p.w, p.f, p.t, sim.pair_hist, sim.plane_hist, sim.slot_hist,
            sim.meshes[0].force, sim.meshes[0].torque, sim.meshes[0].position]


def test_restart_continues_bit_for_bit(tmp_path):
    sim = _pile()
    sim.step(1500)
    assert np.abs(sim.pair_hist).max() > 0 and np.abs(sim.slot_hist).max() > 0  # springs are live
    path = save_checkpoint(sim, tmp_path / "chk.npz")
    sim.step(1500)
    restarted = load_checkpoint(path)
    assert restarted.time_s == pytest.approx(1500 * restarted.dt)
    restarted.step(1500)
    assert restarted.n_rebuilds == sim.n_rebuilds and restarted.step_count == sim.step_count
    for a, b in zip(_state(sim), _state(restarted)):
        assert np.array_equal(a, b)


def test_truncated_checkpoint_is_a_clear_error(tmp_path):
    sim = _pile(n=50)
    path = save_checkpoint(sim, tmp_path / "chk.npz")
    data = path.read_bytes()
    bad = tmp_path / "bad.npz"
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(StateFileError, match="bad.npz"):
        load_checkpoint(bad)
