"""Rigid chips of debris (sim.fracture.chips): exact rigid motion, conserved momenta in flight, coming to
rest on the ground without sinking or bouncing, and loose failed tets leaving the solve."""
import numpy as np
import pytest
from simkit import world

from fissure.sim.model.body import RIGID
from fissure.sim.model.material import Material
from fissure.sim.model.mesh import TetMesh
from fissure.sim.solver import SolverSettings
from fissure.sim.terms.registry import GroundSettings, PieceContactSettings
from fissure.sim.world import World

STONE = Material(E=1e8, nu=0.3, density=1e3, strength=1e9)
CORNERS = np.array([[0.0, 0.0, 0.0], [0.03, 0.004, 0.0], [0.006, 0.02, 0.002], [0.004, 0.002, 0.025]])


def _chip_world(height, ground, gravity):
    mesh = TetMesh(CORNERS + [0.0, height, 0.0], np.array([[0, 1, 2, 3]], np.int32), np.zeros(1, np.int32))
    settings = SolverSettings(gravity=gravity)
    return World(mesh, [STONE], [], settings, terms={"ground": GroundSettings(enabled=ground, friction=0.5)})


def _momenta(x, v, m):
    c = m @ x / m.sum()
    return m @ v, (m[:, None] * np.cross(x - c, v)).sum(axis=0)


def _edge_lengths(x):
    i, j = np.triu_indices(4, 1)
    return np.linalg.norm(x[i] - x[j], axis=1)


def test_a_chip_in_flight_moves_rigidly_and_keeps_its_momenta():
    w = _chip_world(1.0, ground=False, gravity=(0.0, 0.0, 0.0))
    try:
        nodes = w.body.nodes_numpy()
        x0, m = nodes["x"], nodes["mass"]
        c0 = m @ x0 / m.sum()
        v0 = [0.3, -0.1, 0.2] + np.cross([4.0, -7.0, 11.0], x0 - c0)  # tumbling: a general spin
        w.body.set_velocities(v0)
        p0, L0 = _momenta(x0, v0, m)
        w.chips.add(np.array([0]))
        assert (w.body.nodes_numpy()["bc"] == RIGID).all()
        for _ in range(200):
            w.chips.step(5e-3, (0.0, 0.0, 0.0), GroundSettings(enabled=False))
        nodes = w.body.nodes_numpy()
        x, v = nodes["x"], nodes["v"]
        p, L = _momenta(x, v, m)
        assert np.allclose(_edge_lengths(x), _edge_lengths(x0), rtol=1e-12)  # exactly rigid
        assert np.allclose(p, p0, rtol=1e-12) and np.allclose(L, L0, rtol=1e-10)
        assert np.allclose(m @ x / m.sum(), c0 + 200 * 5e-3 * p0 / m.sum(), rtol=1e-12)
        assert np.abs(x - x0).max() > 0.1  # it did move and turn
    finally:
        w.close()


def test_a_dropped_chip_comes_to_rest_on_the_ground_without_sinking():
    g = (0.0, -9.81, 0.0)
    w = _chip_world(0.2, ground=True, gravity=g)
    try:
        w.body.set_velocities(np.tile([1.0, 0.0, 0.5], (4, 1)) + np.cross([0.0, 20.0, 5.0], CORNERS))
        w.chips.add(np.array([0]))
        x0 = w.body.nodes_numpy()["x"]
        lowest, energy = [], []
        m = w.body.nodes_numpy()["mass"]
        for _ in range(400):  # 2 s: it falls 0.2 m in 0.2 s, then lands, slides and settles
            w.chips.step(5e-3, g, GroundSettings(friction=0.5))
            nodes = w.body.nodes_numpy()
            lowest.append(nodes["x"][:, 1].min())
            energy.append(0.5 * m @ (nodes["v"] ** 2).sum(axis=1) + 9.81 * m @ nodes["x"][:, 1])
        x, v = nodes["x"], nodes["v"]
        assert min(lowest) >= -1e-12  # never below the ground
        assert np.allclose(_edge_lengths(x), _edge_lengths(x0), rtol=1e-12)
        assert np.abs(v).max() < 1e-6  # at rest, with no bounce left
        assert x[:, 1].min() == pytest.approx(0.0, abs=1e-9)
        landed = int(np.argmax(np.array(lowest) < 1e-3))
        assert max(energy[landed:]) <= energy[landed - 1]  # the ground never gives energy back
        assert energy[-1] < 0.5 * energy[landed - 1]  # landing without bounce took most of it
    finally:
        w.close()


def test_a_loose_failed_tet_leaves_the_solve_as_a_rigid_chip():
    glassy = Material(E=1e6, nu=0.3, density=1e3, strength=1e9, debris=1.0)  # a chip may come loose
    size = (0.3, 0.1, 0.1)
    with world(size, material=glassy, fracture=True, gravity=(0.0, -9.81, 0.0)) as w:
        m = w.body.n_tets
        inner = np.flatnonzero((w.graph.face_tets[w.graph.tet_faces].min(axis=2) >= 0).all(axis=1))
        t = int(inner[0])
        f = np.ones(m)
        f[t] = 0.04
        w.body.set_degradation(f)
        w.step()  # the failure pass after this step frees the tet and makes it a chip
        T = w.body.tets_numpy()
        bc = w.body.nodes_numpy()["bc"]
        assert (bc[T[t]] == RIGID).all() and (bc == RIGID).sum() == 4
        before = _edge_lengths(w.body.nodes_numpy()["x"][T[t]])
        for _ in range(3):
            w.step()
        x = w.body.nodes_numpy()["x"]
        assert np.allclose(_edge_lengths(x[T[t]]), before, rtol=1e-10)
        assert x[T[t], 1].mean() < w.mesh.X[w.mesh.T[t], 1].mean() - 0.5 * 9.81 * 0.015**2  # it falls


def test_a_chip_sliding_on_its_base_stops_where_coulomb_friction_says():
    g, mu, v0 = 9.81, 0.5, 1.0
    base = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.03], [0.03, 0.0, 0.0], [0.01, 0.02, 0.01]])  # positive volume
    mesh = TetMesh(base, np.array([[0, 1, 2, 3]], np.int32), np.zeros(1, np.int32))
    w = World(mesh, [STONE], [], SolverSettings(gravity=(0.0, -g, 0.0)), terms={"ground": GroundSettings(friction=mu)})
    try:
        w.body.set_velocities(np.tile([v0, 0.0, 0.0], (4, 1)))
        w.chips.add(np.array([0]))
        dt = 1e-3
        for k in range(400):
            w.chips.step(dt, (0.0, -g, 0.0), GroundSettings(friction=mu))
            if np.abs(w.body.nodes_numpy()["v"]).max() < 1e-9:
                break
        x = w.body.nodes_numpy()["x"]
        slid = (x - base)[:, 0].mean()
        assert k * dt == pytest.approx(v0 / (mu * g), rel=0.03)  # decelerates at mu g
        assert slid == pytest.approx(v0**2 / (2 * mu * g), rel=0.03)
        assert np.allclose(x[:, 1], base[:, 1], atol=1e-9) and np.allclose((x - base)[:, 2], 0.0, atol=1e-9)
    finally:
        w.close()


SETTLE = SolverSettings(dt=5e-3, gravity=(0.0, -9.81, 0.0))


def _settle_terms(piece_contact: bool) -> dict:
    return {"ground": GroundSettings(friction=0.5), "pieces": PieceContactSettings(pieces=piece_contact, friction=0.5)}


def _throw_chip_onto_block(piece_contact: bool, held=()):
    """A chip thrown down at 2 m/s onto a 5 cm block (its nodes held by `held`), 60 steps: the
    chip's lowest corner height at every step and its corners' last speed."""
    from fissure.sim.model.mesh import box_bcc, merge

    block = box_bcc((0.2, 0.05, 0.2), (0.0, 0.025, 0.0), 0.025, 0.15, seed=0)
    chip = TetMesh(CORNERS + [-0.01, 0.08, -0.01], np.array([[0, 1, 2, 3]], np.int32), np.zeros(1, np.int32))
    w = World(merge([block, chip]), [STONE], list(held), SETTLE, terms=_settle_terms(piece_contact))
    try:
        corners = block.n_vertices + np.arange(4)
        v = np.zeros((w.body.n_nodes, 3))
        v[corners] = [0.3, -2.0, 0.0]
        w.body.set_velocities(v)
        w.chips.add(np.array([block.n_tets]))
        w.is_chip[block.n_tets] = True
        lowest = []
        for _ in range(60):
            w.step()
            lowest.append(w.body.nodes_numpy()["x"][corners, 1].min())
        return np.array(lowest), np.abs(w.body.nodes_numpy()["v"][corners]).max()
    finally:
        w.close()


def test_a_chip_dropped_on_a_piece_comes_to_rest_on_it_not_inside_it():
    """A rigid chip thrown down onto a block (contact between pieces on) lands on the block's top
    and stays there: its corners meet the block's surface triangles as moving planes; with the
    pieces' contact off it falls through the block to the ground."""
    lowest, speed = _throw_chip_onto_block(True)
    assert lowest.min() > 0.05 - 0.1 * 0.025  # never more than a tenth of an element into the block
    assert lowest[-1] < 0.05 + 0.01 and speed < 0.05  # at rest on its top
    lowest, _ = _throw_chip_onto_block(False)
    assert lowest[-1] < 0.01  # through the block, down to the ground


@pytest.mark.slow  # 13 s; the free piece's case above stays in the fast tier
def test_a_chip_dropped_on_a_held_block_or_on_another_chip_stays_outside_it():
    """A chip's corner meets a piece that a constraint holds, and another chip, as it meets a free
    piece: thrown onto a block held fixed it comes to rest on the block's top; dropped onto a big
    chip resting on the ground no corner of it is ever inside the big one, which without contact
    between pieces it falls through."""
    from fissure.sim.model.mesh import merge
    from fissure.sim.world import Constraint

    lowest, speed = _throw_chip_onto_block(True, [Constraint("fixed", (-0.2, -0.1, -0.2), (0.2, 0.06, 0.2))])
    assert lowest.min() > 0.05 - 0.1 * 0.025 and lowest[-1] < 0.05 + 0.01 and speed < 0.05

    def drop(piece_contact):
        big = TetMesh(4.0 * CORNERS, np.array([[0, 1, 2, 3]], np.int32), np.zeros(1, np.int32))
        centroid = big.X.mean(axis=0)
        small = TetMesh(CORNERS - CORNERS.mean(axis=0) + centroid + [0.0, 0.06, 0.0], np.array([[0, 1, 2, 3]], np.int32),
                        np.zeros(1, np.int32))
        w = World(merge([big, small]), [STONE], [], SETTLE, terms=_settle_terms(piece_contact))
        try:
            w.chips.add(np.array([0, 1]))
            w.is_chip[[0, 1]] = True
            deepest = 0.0
            for _ in range(60):
                w.step()
                x = w.body.nodes_numpy()["x"]
                deepest = max(deepest, _depth_inside(x[4:], x[:4]))
            return deepest
        finally:
            w.close()

    assert drop(True) < 0.1 * 0.03  # a tenth of the small chip's size at most
    assert drop(False) > 0.5 * 0.03


def _depth_inside(points, tet):
    """How far the deepest of `points` is inside the tet (0 if none is): its least distance to the
    tet's face planes."""
    faces = [(1, 2, 3, 0), (0, 3, 2, 1), (0, 1, 3, 2), (0, 2, 1, 3)]
    depth = np.full(len(points), np.inf)
    for a, b, c, d in faces:
        n = np.cross(tet[b] - tet[a], tet[c] - tet[a])
        n /= np.linalg.norm(n)
        n *= np.sign(np.dot(tet[d] - tet[a], n))  # towards the opposite corner: inward
        depth = np.minimum(depth, (points - tet[a]) @ n)
    return float(max(depth.max(), 0.0))
