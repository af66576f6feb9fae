"""Checkpoints (sim.world.checkpoint): a World put back into a stored state steps on bit for bit as
the World that was never stopped, through fracture, node splitting, rigid chips, plastic flow,
collider and ground contact with friction, and a coarse matrix refreshed only every few steps."""
import pytest
from helpers import checkpoint_round_trip, differing_keys

from fissure.sim.model.material import Material
from fissure.sim.model.mesh import box_bcc
from fissure.sim.solver import SolverSettings
from fissure.sim.terms.contact.collider_spec import Collider
from fissure.sim.terms.registry import GroundSettings
from fissure.sim.world import FractureSettings, World


def _wedged_mesh():
    return box_bcc((0.2, 0.1, 0.1), (0.0, 0.05, 0.0), 0.025, 0.15, seed=0)


def _wedged_block():
    """A plastic block split by a wedge on a rough ground; its tets may come loose as chips."""
    mesh = _wedged_mesh()
    wedge = Collider("wedge", center=(0.0, 0.14, 0.0), size=(0.16, 0.06, 0.04), rotation=(0.0, 90.0, 0.0),
                     velocity=(0.0, -0.5, 0.0), friction=0.2)
    material = Material(E=1e7, nu=0.3, density=1e3, strength=3e5, weibull_shape=6, yield_stress=2e5, debris=0.5)
    settings = SolverSettings(dt=2e-3, gravity=(0.0, -9.81, 0.0), coarse_refresh_steps=3)
    return World(mesh, [material], [], settings, FractureSettings(enabled=True), seed=1,
                 terms={"ground": GroundSettings(friction=0.5), "colliders": (wedge,)})


@pytest.mark.slow  # 15-25 s; a killed and resumed CLI run (test_cli_resume.py) stays in the fast tier
def test_a_restored_world_steps_on_bit_for_bit():
    saved, expected, got = checkpoint_round_trip(_wedged_block, 47, 12)
    # the stored state holds what makes this hard: split nodes, chips, plastic flow, contacts
    # with their lagged friction data, and a coarse matrix two steps old
    assert len(saved["body.x"]) > 600 > _wedged_mesh().n_vertices and len(saved["chips.tet"]) > 10
    assert (saved["plastic.alpha"] > 0).any() and (saved["solver.colliders.contact"] >= 0).sum() > 10
    assert (saved["solver.ground.normal_force"] > 0).sum() > 10
    assert int(saved["solver.coarse.steps_since_refresh"]) == 2
    assert got.keys() == expected.keys()
    assert differing_keys(expected, got) == []
    assert int(got["splits"]) > int(saved["splits"])  # the steps after the restore split more nodes
