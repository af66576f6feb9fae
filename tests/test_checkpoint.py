"""Checkpoints (sim.checkpoint): a World put back into a stored state steps on bit for bit as
the World that was never stopped, through fracture, node splitting, rigid chips, plastic flow,
collider and ground contact with friction, and a coarse matrix refreshed only every few steps."""
import io

import numpy as np

from sim.checkpoint import restore_world, world_state
from sim.colliders import Collider
from sim.material import Material
from sim.mesh import box_bcc
from sim.solver import SolverSettings
from sim.world import FractureSettings, World


def _wedged_block():
    """A plastic block split by a wedge on a rough ground; its tets may come loose as chips."""
    mesh = box_bcc((0.2, 0.1, 0.1), (0.0, 0.05, 0.0), 0.025, 0.15, seed=0)
    wedge = Collider("wedge", center=(0.0, 0.14, 0.0), size=(0.16, 0.06, 0.04), rotation=(0.0, 90.0, 0.0),
                     velocity=(0.0, -0.5, 0.0), friction=0.2)
    material = Material(E=1e7, nu=0.3, density=1e3, strength=3e5, weibull_shape=6, yield_stress=2e5, debris=0.5)
    settings = SolverSettings(dt=2e-3, gravity=(0.0, -9.81, 0.0), ground=True, friction=0.5, cg_tol=1e-6,
                              newton_tol=1e-6, coarse_refresh_steps=3)
    return World(mesh, [material], [], settings, FractureSettings(enabled=True), colliders=[wedge], seed=1)


def test_a_restored_world_steps_on_bit_for_bit():
    first = _wedged_block()
    try:
        for _ in range(47):
            first.step()
        stored = io.BytesIO()
        np.savez(stored, **world_state(first))  # through a file, as `fissure run` keeps it
        for _ in range(12):
            first.step()
        expected = world_state(first)
    finally:
        first.close()
    stored.seek(0)
    saved = dict(np.load(stored))
    # the stored state holds what makes this hard: split nodes, chips, plastic flow, contacts
    # with their lagged friction data, and a coarse matrix two steps old
    assert len(saved["body.x"]) > 600 > first.mesh.n_vertices and len(saved["chips.tet"]) > 10
    assert (saved["plastic.alpha"] > 0).any() and (saved["solver.colliders.contact"] >= 0).sum() > 10
    assert (saved["solver.ground.normal_force"] > 0).sum() > 10
    assert int(saved["solver.coarse.steps_since_refresh"]) == 2

    second = _wedged_block()  # in the first one's device buffers, which hold its last state
    try:
        restore_world(second, saved)
        for _ in range(12):
            second.step()
        got = world_state(second)
    finally:
        second.close()
    assert got.keys() == expected.keys()
    differ = [k for k in expected if got[k].shape != expected[k].shape or got[k].tobytes() != expected[k].tobytes()]
    assert differ == []
    assert int(got["splits"]) > int(saved["splits"])  # the steps after the restore split more nodes
