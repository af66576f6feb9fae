"""Kinematic constraints that turn their nodes: a node with rest position X is at
pivot + velocity t + R(angular_velocity t) (X - pivot) while held, and leaves with the rigid
motion's velocity when released (sim.terms.inertia)."""
import numpy as np
from simkit import RUBBER, world

from fissure.sim.world import Constraint

SIZE = (0.2, 0.1, 0.1)
DT = 5e-3
EVERYWHERE = ((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0))


def turned_about_z(X, pivot, velocity, rate, t):
    """The rigid motion's positions at t, rotating about z (written out, not Rodrigues)."""
    c, s = np.cos(rate * t), np.sin(rate * t)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return pivot + t * np.asarray(velocity) + (X - pivot) @ Rz.T


def test_a_turning_held_block_follows_its_rigid_motion_exactly_and_keeps_its_shape():
    """Every node held by one constraint turning at 3 rad/s about z through (0.05, 0, 0) and
    drifting along x: after each step each node is exactly where the rigid motion puts it, and
    the block holds no strain energy (it only turns: F is a rotation)."""
    pivot, velocity, rate = np.array([0.05, 0.0, 0.0]), (0.1, 0.0, 0.02), 3.0
    turn = Constraint("kinematic", *EVERYWHERE, velocity=velocity, angular_velocity=(0.0, 0.0, rate),
                      pivot=tuple(pivot))
    with world(SIZE, constraints=[turn], dt=DT) as w:
        X = w.body.nodes_numpy()["rest"]
        for k in range(1, 7):
            w.step()
            x = w.body.nodes_numpy()["x"]
            np.testing.assert_allclose(x, turned_about_z(X, pivot, velocity, rate, k * DT), rtol=0, atol=1e-12)
            assert abs(w.solver.elastic_energy()) < 1e-12 * RUBBER.E * np.prod(SIZE)
        assert np.degrees(rate * 6 * DT) > 5  # it did turn


def test_the_pivot_defaults_to_the_centre_of_the_region():
    """Without a pivot the block turns about the axis through its region's centre: a region
    centred on (0.1, 0, 0) turns the block about that point, not the origin."""
    rate = 2.0
    turn = Constraint("kinematic", (-0.8, -1.0, -1.0), (1.0, 1.0, 1.0), angular_velocity=(0.0, 0.0, rate))
    with world(SIZE, constraints=[turn], dt=DT) as w:
        X = w.body.nodes_numpy()["rest"]
        for _ in range(3):
            w.step()
        x = w.body.nodes_numpy()["x"]
        np.testing.assert_allclose(x, turned_about_z(X, np.array([0.1, 0.0, 0.0]), (0, 0, 0), rate, 3 * DT),
                                   rtol=0, atol=1e-12)


def test_a_released_turning_block_leaves_with_the_rigid_motions_momentum():
    """Released after 4 steps (no gravity), the free block carries on with the momentum of the
    rigid motion at the release: p = M u + w x M (x_cm - c(t)), c(t) = pivot + u t; nothing
    outside acts on it, so backward Euler keeps p to the solver's tolerance."""
    pivot, velocity, rate = np.array([-0.1, 0.0, 0.0]), (0.0, 0.3, 0.0), 4.0
    release = 4 * DT - 1e-9
    turn = Constraint("kinematic", *EVERYWHERE, velocity=velocity, until=release,
                      angular_velocity=(0.0, 0.0, rate), pivot=tuple(pivot))
    with world(SIZE, constraints=[turn], dt=DT) as w:
        for _ in range(4):
            w.step()
        nodes = w.body.nodes_numpy()
        m, x = nodes["mass"], nodes["x"]
        M, x_cm = m.sum(), (m[:, None] * x).sum(axis=0) / m.sum()
        expected = M * np.asarray(velocity) + np.cross([0.0, 0.0, rate], M * (x_cm - pivot - 4 * DT * np.asarray(velocity)))
        for _ in range(3):
            w.step()
        nodes = w.body.nodes_numpy()
        assert (nodes["bc"] == 0).all()  # all released
        p = (nodes["mass"][:, None] * nodes["v"]).sum(axis=0)
        np.testing.assert_allclose(p, expected, rtol=1e-6, atol=1e-9 * M)
        assert np.linalg.norm(expected) > 0.5 * M * 0.3  # the turn adds to the drift: a real check


def test_a_twisted_tube_restored_from_a_checkpoint_tears_on_bit_for_bit():
    """The twisted tube (golden preset) stored two steps before it tears and restored into a new
    World steps on through the tear bit for bit: the turn of every held node, split ones too, is
    in the checkpoint (Body.NODE_STATE) and copied to the nodes a split makes."""
    from helpers import checkpoint_round_trip, differing_keys, scene_world

    from fissure.sim.model.body import KINEMATIC

    saved, expected, got = checkpoint_round_trip(lambda: scene_world("tube")[2], 10, 8)
    assert int(expected["splits"]) > int(saved["splits"])  # it tore after the checkpoint
    turning = expected["body.bc"] == KINEMATIC
    assert np.all(expected["body.bc_angular_velocity"][turning] == (4.0, 0.0, 0.0))
    assert np.all(expected["body.bc_pivot"][turning] == (0.3, 0.3, 0.0))
    assert differing_keys(expected, got) == []
