"""The energy seam (sim.terms.contract, sim.solver.system): a node term added from outside the
solver joins the energy, gradient, Hessian and line search through the contract alone, and its
step cap keeps the line search's iterates feasible."""
import numpy as np
import pytest
import taichi as ti
from simkit import bare_solver

from fissure.sim.model.body import FREE
from fissure.sim.model.material import Material
from fissure.sim.model.mesh import box_bcc
from fissure.sim.solver import SolverSettings
from fissure.sim.terms.contract import Term

vec3 = ti.math.vec3
mat3 = ti.math.mat3
WALL = 0.0  # y of the plane the capping term keeps every node above


@ti.data_oriented
class Spring(Term):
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


@ti.data_oriented
class NotFiniteCurvature(Spring):
    """The spring with a NaN Hessian block (an overflowed term) and a finite gradient."""

    name = "not_finite_curvature"

    @ti.func
    def block(self, i):
        nan = ti.sqrt(-self.body.x[i][1] - 1.0)  # (positions are above -1: NaN, not a constant)
        return nan * ti.Matrix.identity(float, 3)


def _solver(extra):
    mesh = box_bcc((0.2, 0.1, 0.1), (0.0, 0.1, 0.0), 0.05, 0.15, seed=0)
    rubber = Material(E=1e5, nu=0.3, density=1e3, strength=1e9)
    return bare_solver(mesh, rubber, SolverSettings(gravity=(0.0, -9.81, 0.0)), extra)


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


def test_a_direction_that_a_term_caps_at_nothing_is_stuck_at_once_and_moves_nothing():
    """The body's lowest nodes on the spring's wall, the direction down: the cap allows no step at
    all, so the search is stuck (the Newton policy splits the step) and x stays where it was."""
    from fissure.sim.solver.line_search import STUCK

    solver, body = _solver([Spring])
    n = body.n_nodes
    body.set_velocities(np.zeros((n, 3)))
    solver.begin_step(0.0)
    x = body.nodes_numpy()["x"]
    x[:, 1] += WALL - x[:, 1].min()  # the lowest nodes touch the wall
    body.set_positions(x)
    solver.gradient()
    dx = np.zeros((n, 3))
    dx[:, 1] = -0.01
    assert solver.line_search_along(dx) == STUCK
    assert np.array_equal(body.nodes_numpy()["x"], x)
    dx[:, 1] = 0.01  # away from the wall: not capped
    assert solver.line_search_along(dx) > 0


def test_a_tet_that_has_lost_its_stiffness_adds_nothing_however_far_it_is_stretched():
    """A fully degraded tet (degradation 0) stretched 1e60 times: its law would overflow there
    (energy ~ lam J^2, J ~ 1e180), and weight 0 times inf is NaN, which read as a converged Newton
    step (CG stops at once). It adds exactly nothing: the energy, gradient and Hessian are the
    inertia's alone."""
    from fissure.sim.model.mesh import TetMesh

    X = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.05, 0.0], [0.0, 0.0, 0.05]])
    mesh = TetMesh(X, np.array([[0, 1, 2, 3]], np.int32), np.zeros(1, np.int32))
    rubber = Material(E=1e5, nu=0.3, density=1e3, strength=1e9)
    solver, body = bare_solver(mesh, rubber, SolverSettings(gravity=(0.0, 0.0, 0.0)))
    body.degradation[0] = 0.0
    solver.begin_step(0.0)  # x~ = x (at rest)
    x = X * 1e60
    body.set_positions(x)
    m = body.nodes_numpy()["mass"]
    dt = solver.settings.dt
    inertia = 0.5 * np.sum(m[:, None] * (x - X) ** 2) / dt**2
    assert solver.energy() == pytest.approx(inertia, rel=1e-12)
    assert np.allclose(solver.gradient(), m[:, None] * (x - X) / dt**2, rtol=1e-12)
    v = np.random.default_rng(1).normal(size=(4, 3))
    assert np.allclose(solver.hessian_product(v), m[:, None] * v / dt**2, rtol=1e-12)


def test_a_newton_system_that_is_not_finite_stops_the_run_with_where_and_when():
    """A NaN in the Newton matrix (its gradient finite) read as a converged step: CG stopped at
    once and dx was 0, so the solids froze until a tet's energy tripped the guard steps later.
    Now the step stops with a BlowUp naming it."""
    from fissure.sim.errors import BlowUp

    solver, _body = _solver([NotFiniteCurvature])
    with pytest.raises(BlowUp, match=r"step 7 \(t = 0.0050 s\): the Newton system is not finite"):
        solver.step(0.0, 7)
