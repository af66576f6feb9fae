"""The energy seam (sim.energies, sim.solver.system): a node term added from outside the solver
joins the energy, gradient, Hessian and line search through the interface alone, and its step cap
keeps the line search's iterates feasible."""
import numpy as np
import pytest
import taichi as ti

from sim.body import FREE
from sim.material import Material
from sim.mesh import box_bcc
from sim.solver import SolverSettings
from simkit import bare_solver

vec3 = ti.math.vec3
mat3 = ti.math.mat3
WALL = 0.0  # y of the plane the capping term keeps every node above


@ti.data_oriented
class Spring:
    """E = k/2 |x_i - anchor|^2 per node: a test term with energy, gradient and Hessian."""

    name = "spring"
    k = 50.0

    def __init__(self, body, inertia):
        self.body = body

    @ti.func
    def energy(self, i):
        d = self.body.x[i] - vec3(0.0, 1.0, 0.0)
        return 0.5 * self.k * d.dot(d)

    @ti.func
    def gradient(self, i):
        return self.k * (self.body.x[i] - vec3(0.0, 1.0, 0.0))

    @ti.func
    def block(self, i):
        return self.k * ti.Matrix.identity(float, 3)

    @ti.func
    def product(self, i, v):
        return self.k * v

    @ti.func
    def max_step(self, i, dx):
        """No node may get closer to the wall than a tenth of its gap (a barrier's safeguard)."""
        cap = 1.0
        gap = self.body.x[i][1] - WALL
        if dx[1] < 0 and gap + dx[1] < 0.1 * gap:
            cap = 0.9 * gap / -dx[1]
        return cap


def _solver(extra):
    mesh = box_bcc((0.2, 0.1, 0.1), (0.0, 0.1, 0.0), 0.05, 0.15, seed=0)
    rubber = Material(E=1e5, nu=0.3, density=1e3, strength=1e9)
    return bare_solver(mesh, rubber, SolverSettings(gravity=(0.0, -9.81, 0.0), ground=False), extra)


def test_a_node_term_from_outside_joins_energy_gradient_hessian_and_caps_the_step():
    solver, body = _solver([Spring])
    plain, plain_body = _solver([])
    n = body.n_nodes
    x0 = body.nodes_numpy()["x"]
    for s, b in ((solver, body), (plain, plain_body)):
        b.set_velocities(np.tile([0.0, -20.0, 0.0], (n, 1)))  # x~ lies 0.1 m below x
        s.begin_step(0.0)
        b.set_positions(x0)
    # the spring's energy and gradient are added to the plain potential
    extra = 0.5 * Spring.k * np.sum((x0 - [0.0, 1.0, 0.0]) ** 2)
    assert abs(solver.energy() - plain.energy() - extra) < 1e-9 * extra
    g, g_plain = solver.gradient(), plain.gradient()
    assert np.allclose(g - g_plain, Spring.k * (x0 - [0.0, 1.0, 0.0]), rtol=1e-10, atol=1e-9)
    v = np.random.default_rng(0).normal(size=(n, 3))
    assert np.allclose(solver.hessian_product(v) - plain.hessian_product(v), Spring.k * v, rtol=1e-9, atol=1e-6)
    # a step that would take the lowest nodes through the wall is capped at 90% of their gap
    gap = x0[:, 1] - WALL
    dx = np.zeros((n, 3))
    dx[:, 1] = -0.1  # to x~: lowers the energy, but takes the lowest nodes through the wall
    free = body.nodes_numpy()["bc"] == FREE
    assert free.all()
    for s in (solver, plain):
        s.gradient()
    solver.line_search_along(dx)
    assert gap.min() < 0.1
    assert body.nodes_numpy()["x"][:, 1].min() == pytest.approx(WALL + 0.1 * gap.min(), rel=1e-9)
    plain.line_search_along(dx)  # without the cap the full step is taken (it lowers the energy)
    assert plain_body.nodes_numpy()["x"][:, 1].min() < WALL
