"""Ground contact with friction inside the implicit solve: the friction potential's gradient
against finite differences and its Newton curvature (exact across the slip, a majoriser along
it), and a box sliding on the ground stops where Coulomb's law
says, at every resolution (friction acts over the whole contact patch through the solve)."""
import numpy as np
import pytest
import taichi as ti
from simkit import bare_solver

from fissure.sim.model.material import Material
from fissure.sim.model.mesh import box_bcc
from fissure.sim.solver import SolverSettings
from fissure.sim.terms.contact import penalty as contact
from fissure.sim.terms.contact.ground import carries_force
from fissure.sim.terms.contact.penalty import FRICTION_SLIP_VELOCITY, GROUND_PENALTY
from fissure.sim.terms.registry import GroundSettings
from fissure.sim.world import FractureSettings, World

pytestmark = pytest.mark.xdist_group("test_contact")  # its module fixtures are built in one worker

G, MU, V0 = 9.81, 0.5, 1.0


@pytest.fixture(scope="module")
def ground_solver():
    """One solver for the tests below (each new Body compiles the solver's kernels again), and
    its rest positions."""
    solver, body = _ground_solver()
    return solver, body, body.nodes_numpy()["x"].copy()


def _ground_solver(dt=5e-3, friction=MU):
    mesh = box_bcc((0.2, 0.1, 0.1), (0.0, 0.04, 0.0), 0.05, 0.15, seed=0)  # its lowest layer below y = 0
    rubber = Material(E=1e5, nu=0.3, density=1e3, strength=1e9)
    return bare_solver(mesh, rubber, SolverSettings(dt=dt, gravity=(0.0, -G, 0.0)), ground=GroundSettings(friction=friction))


def test_friction_gradient_and_hessian_across_the_slip_match_finite_differences(ground_solver):
    solver, body, x0 = ground_solver
    solver.term("ground").friction[None] = MU
    body.set_positions(x0)
    solver.finish_step(body.n_nodes)  # as after a step ending at x0: its normal forces are recorded
    solver.begin_step(0.0)
    body.set_positions(x0)
    contact = x0[:, 1] < 0
    assert contact.sum() >= 8
    eps = FRICTION_SLIP_VELOCITY * 5e-3
    rng = np.random.default_rng(1)
    slip = np.zeros_like(x0)
    # slips in the static (smoothed) regime, at its edge and far in the kinetic one
    slip[:, [0, 2]] = rng.normal(size=(len(x0), 2)) * rng.choice([0.3 * eps, 0.9 * eps, 50 * eps], (len(x0), 1))
    x = x0 + slip
    # the curvature is exact across each node's slip and along the normal (along the slip it is
    # the majoriser's: test_friction_curvature_majorises_the_friction_potential)
    across = np.cross(slip, [0.0, 1.0, 0.0])
    across /= np.maximum(np.linalg.norm(across, axis=1, keepdims=True), 1e-300)
    random = rng.normal(size=x0.shape)
    random -= np.einsum("ij,ij->i", random, slip)[:, None] * slip / np.maximum(np.einsum("ij,ij->i", slip, slip), 1e-300)[:, None]
    for direction in (random, np.where(contact[:, None], across, 0.0)):
        v = direction * eps * 1e-3
        body.set_positions(x + v)
        e_plus, g_plus = solver.energy(), solver.gradient()
        body.set_positions(x - v)
        e_minus, g_minus = solver.energy(), solver.gradient()
        body.set_positions(x)
        g = solver.gradient()
        hv = solver.hessian_product(v)
        assert (e_plus - e_minus) / 2 == pytest.approx(np.sum(g * v), rel=1e-5)
        assert np.allclose((g_plus - g_minus) / 2, hv, rtol=1e-4, atol=1e-6 * np.abs(hv).max())


@ti.kernel
def _friction_terms(u: ti.types.ndarray(dtype=ti.math.vec3, ndim=1), du: ti.types.ndarray(dtype=ti.math.vec3, ndim=1),
                    out: ti.types.ndarray(ndim=2), eps: float):
    n = ti.math.vec3(0.0, 1.0, 0.0)
    for i in u:
        K = contact.friction_hessian(u[i], n, 1.0, eps, True)
        out[i, 0] = contact.friction_energy(u[i], 1.0, eps)
        out[i, 1] = contact.friction_energy(u[i] + du[i], 1.0, eps)
        out[i, 2] = contact.friction_gradient(u[i], 1.0, eps).dot(du[i])
        out[i, 3] = du[i].dot(K @ du[i])


def test_friction_curvature_majorises_the_friction_potential():
    """D(u + du) <= D(u) + g . du + du K du / 2 for any slip u and change du in the tangent plane
    (so a Newton step never carries a sliding node past where it stops), with equality to second
    order across the slip."""
    eps = 1e-5
    rng = np.random.default_rng(3)
    k = 4000
    u = np.zeros((k, 3))
    u[:, [0, 2]] = rng.normal(size=(k, 2)) * rng.choice([0.2 * eps, 0.9 * eps, 3 * eps, 100 * eps], (k, 1))
    du = np.zeros((k, 3))
    du[:, [0, 2]] = rng.normal(size=(k, 2)) * eps * rng.choice([0.01, 1.0, 30.0], (k, 1))
    out = np.zeros((k, 4))
    _friction_terms(u, du, out, eps)
    model = out[:, 0] + out[:, 2] + 0.5 * out[:, 3]
    assert np.all(out[:, 1] <= model + 1e-12 * eps)
    small = np.zeros((k, 3))  # across the slip, to second order
    small[:, [0, 2]] = np.column_stack([-u[:, 2], u[:, 0]]) / np.linalg.norm(u, axis=1, keepdims=True) * 1e-4 * eps
    _friction_terms(u, small, out, eps)
    third = 1e-10 * eps  # |du|^3 / eps^2 scale of the cubic remainder
    assert np.allclose(out[:, 1], out[:, 0] + out[:, 2] + 0.5 * out[:, 3], rtol=0, atol=third)


def test_sliding_nodes_feel_mu_times_their_normal_force(ground_solver):
    """Far in the kinetic regime each contact node's friction force is mu lambda_i, lambda_i its
    penalty force at the end of the last step, against the slip."""
    solver, body, x0 = ground_solver
    slip = np.zeros_like(x0)
    slip[:, 0], slip[:, 2] = 0.01, -0.02  # 0.022 m: 4,000 eps
    body.set_positions(x0)
    body.set_velocities(np.zeros_like(x0))
    solver.term("ground").step_force.fill(0.0)  # a first contact: no force carried from a step before
    solver.finish_step(body.n_nodes)  # the normal forces of x0
    solver.begin_step(0.0)
    body.set_positions(x0 + slip)
    gradient = {}
    for mu in (0.0, MU):
        solver.term("ground").friction[None] = mu
        gradient[mu] = solver.gradient()
    force = gradient[0.0] - gradient[MU]  # -dD/dx
    nodes = body.nodes_numpy()
    lam = GROUND_PENALTY * nodes["mass"] / 5e-3**2 * np.maximum(-x0[:, 1], 0.0)
    unit = slip / np.linalg.norm(slip, axis=1, keepdims=True)
    assert lam.max() > 0 and np.allclose(force, -MU * lam[:, None] * unit, rtol=1e-9, atol=1e-9 * lam.max())


@pytest.mark.parametrize("cell", [0.05, 0.025])
def test_a_box_sliding_on_the_ground_stops_after_v2_over_2_mu_g(cell):
    mesh = box_bcc((0.2, 0.1, 0.2), (0.0, 0.05, 0.0), cell, 0.0, seed=0)
    steel_ish = Material(E=1e7, nu=0.3, density=1e3, strength=1e9)
    settings = SolverSettings(dt=5e-3, gravity=(0.0, -G, 0.0), cg_tol=1e-6, newton_tol=1e-6)
    w = World(mesh, [steel_ish], [], settings, FractureSettings(enabled=False),
              initial_velocity=np.tile([V0, 0.0, 0.0], (mesh.n_vertices, 1)), terms={"ground": GroundSettings(friction=MU)})
    try:
        x0 = mesh.X[:, 0].mean()
        stopped = None
        for k in range(100):  # 0.5 s; it should stop after v0 / (mu g) = 0.204 s
            w.step()
            nodes = w.body.nodes_numpy()
            vx = np.average(nodes["v"][:, 0], weights=nodes["mass"])
            if stopped is None and vx < 1e-3:
                stopped = w.time
        slid = np.average(nodes["x"][:, 0], weights=nodes["mass"]) - x0
    finally:
        w.close()
    assert slid == pytest.approx(V0**2 / (2 * MU * G), rel=0.05)
    assert stopped == pytest.approx(V0 / (MU * G), rel=0.05)
    assert abs(vx) < 1e-3 and np.abs(nodes["x"][:, 2] - mesh.X[:, 2]).max() < 1e-4  # at rest, straight


def _resting_depth(size, cell, resting, steps=40) -> float:
    """How deep the lowest node of an elastic box set down on the ground is after `steps` steps
    (m; negative: above it)."""
    mesh = box_bcc(size, (0.0, size[1] / 2, 0.0), cell, 0.0, seed=0)
    soft = Material(E=1e6, nu=0.3, density=1e3, strength=1e9)
    settings = SolverSettings(dt=5e-3, gravity=(0.0, -G, 0.0), cg_tol=1e-6, newton_tol=1e-6)
    w = World(mesh, [soft], [], settings, FractureSettings(enabled=False),
              terms={"ground": GroundSettings(resting=resting)})
    try:
        for _ in range(steps):
            w.step()
        return float(-w.body.nodes_numpy()["x"][:, 1].min())
    finally:
        w.close()


@pytest.mark.parametrize("size, cell", [((0.2, 0.2, 0.2), 0.05), ((0.2, 0.8, 0.2), 0.05),
                                        pytest.param((0.2, 0.2, 0.2), 0.025, marks=pytest.mark.slow)])
def test_the_ground_multiplier_holds_a_body_at_the_surface_whatever_its_height_or_mesh(size, cell):
    """With the contact force carried from step to step (resting = "multiplier") a box set on the
    ground rests within a micrometre of it after 0.2 s; the penalty alone lets its lowest nodes
    sink by the weight they carry over the penalty stiffness: 49 um for a 0.2 m cube at 0.05 m
    cells, 79 um at 0.025 m, 194 um under a box four times taller (docs/physics.md)."""
    assert abs(_resting_depth(size, cell, "multiplier")) < 1e-6
    if size[1] > 0.5:
        assert _resting_depth(size, cell, "penalty") > 1e-4


def test_auto_resting_carries_the_ground_force_with_backward_euler_only():
    assert carries_force("auto", "backward_euler") and not carries_force("auto", "newmark")
    assert carries_force("multiplier", "newmark") and not carries_force("penalty", "backward_euler")
    assert GroundSettings().resting == "auto"
