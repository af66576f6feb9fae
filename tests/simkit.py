"""Small worlds for the physics tests (import as `from simkit import ...`)."""
import contextlib

import numpy as np

from fissure.sim.model.material import Material
from fissure.sim.model.mesh import box_bcc
from fissure.sim.solver import SolverSettings
from fissure.sim.terms.registry import GroundSettings
from fissure.sim.world import Constraint, FractureSettings, World

RUBBER = Material(E=1e6, nu=0.45, density=1e3, strength=1e9, weibull_shape=8.0)
NO_GROUND = GroundSettings(enabled=False)


@contextlib.contextmanager
def world(size=(0.4, 0.1, 0.1), cell=0.05, material=RUBBER, constraints=(), seed=0, jitter=0.15,
          fracture=False, fibre=None, ground=NO_GROUND, load_rule="faces", **settings):
    """A box world (with a uniform fibre direction if given, no ground unless `ground` says);
    closed afterwards so the next test reuses its device buffers. `settings` are the solver's."""
    mesh = box_bcc(size, (0.0, 0.0, 0.0), cell, jitter, seed=seed)
    if fibre is not None:
        mesh.tet_fibre = np.tile(np.asarray(fibre, dtype=np.float64) / np.linalg.norm(fibre), (mesh.n_tets, 1))
    defaults = dict(gravity=(0.0, 0.0, 0.0), cg_tol=1e-8, newton_tol=1e-8, cg_max_iters=2000)
    defaults.update(settings)
    fracture_settings = FractureSettings(enabled=fracture, load_rule=load_rule)
    w = World(mesh, [material], list(constraints), SolverSettings(**defaults), fracture_settings, seed=seed,
              terms={"ground": ground})
    try:
        yield w
    finally:
        w.close()


def end_region(size, side, width=1e-6):
    """Constraint region of the nodes on the -x (side=-1) or +x (side=+1) end face."""
    half = np.asarray(size) / 2
    lo = [-1.0, -1.0, -1.0]
    hi = [1.0, 1.0, 1.0]
    if side < 0:
        hi[0] = -half[0] + width
    else:
        lo[0] = half[0] - width
    return tuple(lo), tuple(hi)


def fixed_end(size, side=-1, width=1e-6):
    return Constraint("fixed", *end_region(size, side, width))


def pulled_end(size, velocity, side=1, width=1e-6):
    return Constraint("kinematic", *end_region(size, side, width), velocity=tuple(velocity))


def snh_cauchy(F, mu, lam):
    """Reference stable neo-Hookean Cauchy stress in numpy (sim.fem's formula)."""
    J = np.linalg.det(F)
    cof = J * np.linalg.inv(F).T
    P = mu * F + ((lam + mu) * (J - 1) - mu) * cof
    return P @ F.T / J


def bare_solver(mesh, material, settings, extra_node_terms=(), length_scale=0.05, ground=NO_GROUND):
    """An ImplicitEuler on its own Body (no World, no fracture) with the ground term (`ground`:
    its settings) and `extra_node_terms` (classes, built as cls(body, inertia)): (solver, body).
    Each call compiles the solver's kernels for the new Body, so share one per module."""
    from fissure.sim.model.body import Body
    from fissure.sim.model.material import per_tet
    from fissure.sim.solver.newton import ImplicitEuler
    from fissure.sim.terms.contract import RunScale
    from fissure.sim.terms.elastic.law import TetLaw
    from fissure.sim.world.pool import build_terms

    body = Body(512, 2048)
    arrays = per_tet([material], mesh.tet_material)
    law = TetLaw(body, material.terms)
    body.upload_mesh(mesh.X, mesh.T, arrays["density"])
    law.load(arrays)
    inertia, built = build_terms(body, ("ground",))
    law.bind_time_step(inertia.dt)
    built["ground"].configure(ground, RunScale(length_scale, material.E))
    terms = [built["ground"]] + [cls(body, inertia) for cls in extra_node_terms]
    return ImplicitEuler(body, law, inertia, terms, (), settings, length_scale=length_scale), body


def ringing_bar(steps: int, size=(0.4, 0.1, 0.1), **settings) -> tuple[np.ndarray, np.ndarray]:
    """Kinetic and kinetic-plus-elastic energy per step of a free bar set ringing in its first
    axial mode (v = 0.05 sin(pi x / L) m/s along it: no net momentum), no gravity; `settings`
    as world()'s (material, dt, integrator, ...)."""
    with world(size, **settings) as w:
        X = w.body.nodes_numpy(("x",))["x"]
        v = np.zeros_like(X)
        v[:, 0] = 0.05 * np.sin(np.pi * X[:, 0] / size[0])
        w.body.set_velocities(v)
        kinetic, total = [], []
        for _ in range(steps):
            w.step()
            e = w.measures()["energy"]
            kinetic.append(e["kinetic"])
            total.append(e["kinetic"] + e["elastic"])
    return np.array(kinetic), np.array(total)


def potential_derivatives(w, seed: int, h: float = 1e-6):
    """The step's potential about a state 5 % of an edge off the rest shape (free nodes moved at
    random), along a random direction d of the free nodes, with the exact Hessian: (g . d, its
    central difference, H d, the gradient's central difference, the state). The body is left at
    that state."""
    s = w.solver
    s.begin_step(0.0)
    rng = np.random.default_rng(seed)
    free = w.body.nodes_numpy()["bc"] == 0
    x = w.body.nodes_numpy()["x"] + np.where(free[:, None], 0.05 * w.mean_edge_length * rng.normal(size=(w.n_nodes, 3)), 0)
    d = np.where(free[:, None], rng.normal(size=(w.n_nodes, 3)), 0.0)
    s.exact_hessian()

    def energy_grad(y):
        w.body.set_positions(y)
        return s.energy(), s.gradient()

    (e_p, g_p), (e_m, g_m) = energy_grad(x + h * d), energy_grad(x - h * d)
    _, g = energy_grad(x)
    return np.sum(g * d), (e_p - e_m) / (2 * h), s.hessian_product(d), (g_p - g_m) / (2 * h), x
