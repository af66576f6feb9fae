"""Mass-proportional damping (sim.terms.damping), a node term added through the registry alone:
backward Euler's closed forms for a body moving freely and for one falling, its energy's
derivatives by finite differences, and its scene key."""
import numpy as np
import pytest

from fissure.sim.model.material import Material
from fissure.sim.model.mesh import box_bcc
from fissure.sim.solver import SolverSettings
from fissure.sim.terms.registry import DampingSettings, GroundSettings
from fissure.sim.world import FractureSettings, World

JELLY = Material(E=1e5, nu=0.3, density=1e3, strength=1e9)
DT = 5e-3


def _box_world(alpha: float, gravity=(0.0, 0.0, 0.0), v0=(0.0, 0.0, 0.0)) -> World:
    mesh = box_bcc((0.2, 0.1, 0.1), (0.0, 0.5, 0.0), 0.05, 0.15, seed=0)
    settings = SolverSettings(dt=DT, gravity=gravity, cg_tol=1e-10, newton_tol=1e-10, cg_max_iters=2000)
    return World(mesh, [JELLY], [], settings, FractureSettings(enabled=False),
                 initial_velocity=np.tile(v0, (mesh.n_vertices, 1)),
                 terms={"ground": GroundSettings(enabled=False), "mass_damping": DampingSettings(mass=alpha)})


def test_a_body_moving_freely_keeps_one_over_one_plus_alpha_dt_of_its_velocity_per_step():
    """m (v' - v) / dt = -alpha m v' for a rigid translation (no strain, no other force)."""
    alpha, v0 = 4.0, np.array([1.0, -0.5, 0.25])
    w = _box_world(alpha, v0=v0)
    try:
        for k in range(1, 21):
            w.step()
            v = w.body.nodes_numpy()["v"]
            assert np.allclose(v, v0 / (1.0 + alpha * DT) ** k, rtol=1e-5, atol=1e-7)
    finally:
        w.close()


def test_a_falling_body_approaches_g_over_alpha():
    """v_{n+1} = (v_n + dt g) / (1 + alpha dt) from rest: v_N = g / alpha (1 - (1 + alpha dt)^-N)."""
    alpha, g = 25.0, 9.81
    w = _box_world(alpha, gravity=(0.0, -g, 0.0))
    try:
        n_steps = 120
        for _ in range(n_steps):
            w.step()
        v = w.body.nodes_numpy()["v"][:, 1]
        expected = -g / alpha * (1.0 - (1.0 + alpha * DT) ** -n_steps)
        assert np.allclose(v, expected, rtol=1e-4)
        assert abs(v.mean() + g / alpha) < 0.01 * g / alpha  # within 1 % of the terminal velocity
    finally:
        w.close()


def test_the_damping_energy_has_the_gradient_and_hessian_it_says():
    """Central differences of D + the rest of the potential against the assembled gradient, and of
    the gradient against the Hessian's product, with and without the term: the difference is the
    term's alone, alpha m / dt (x - x_n) and alpha m / dt v."""
    alpha = 3.0
    worlds = (_box_world(alpha, v0=(0.3, 0.0, 0.0)), _box_world(0.0, v0=(0.3, 0.0, 0.0)))
    try:
        damped, plain = (w.solver for w in worlds)
        assert damped.term("mass_damping") is not None and plain.term("mass_damping") is None  # compiled only when used
        rng = np.random.default_rng(1)
        n = worlds[0].body.n_nodes
        shake = 1e-3 * rng.normal(size=(n, 3))
        for w in worlds:
            w.solver.begin_step(0.0)
            w.body.set_positions(w.body.nodes_numpy()["x"] + shake)
        x, x_prev = worlds[0].body.nodes_numpy()["x"], worlds[0].body.x_prev.to_numpy()[:n]
        mass = worlds[0].body.nodes_numpy()["mass"]
        weight = alpha * mass / DT
        g = damped.gradient() - plain.gradient()
        assert np.allclose(g, weight[:, None] * (x - x_prev), rtol=1e-8, atol=1e-12)
        d = rng.normal(size=(n, 3))
        assert np.allclose(damped.hessian_product(d) - plain.hessian_product(d), weight[:, None] * d, rtol=1e-8)
        h = 1e-6
        e = []
        for sign in (1.0, -1.0):
            worlds[0].body.set_positions(x + sign * h * d)
            e.append(damped.energy())
        worlds[0].body.set_positions(x)
        assert (e[0] - e[1]) / (2 * h) == pytest.approx(float(np.sum(damped.gradient() * d)), rel=1e-5)
    finally:
        for w in worlds:
            w.close()


def test_the_scene_key_reads_and_refuses_like_every_key(tmp_path):
    from fissure.app.errors import UserError
    from fissure.app.scene.load import load_scene

    base = (load_scene("slab").source).read_text()
    path = tmp_path / "damped.toml"
    path.write_text(base + "\n[damping]\nmass = 2.5\n")
    assert load_scene(str(path)).terms["mass_damping"] == DampingSettings(mass=2.5)
    path.write_text(base + "\n[damping]\nmass = -1\n")
    with pytest.raises(UserError, match=r"damped.toml: damping.mass = -1: must be >= 0"):
        load_scene(str(path))
    path.write_text(base + "\n[damping]\nalpha = 1\n")
    with pytest.raises(UserError, match=r"damping.alpha = 1: unknown key \(did you mean 'mass'\?\)"):
        load_scene(str(path))


def test_a_materials_rayleigh_alpha_damps_its_nodes_as_the_scenes_rate_would():
    """rayleigh_alpha = 4 on the material and no [damping]: the same velocities as [damping] mass
    = 4 (to round-off); a box of two materials, one undamped, gives each node the mass-weighted
    mean of its tets' rates."""
    from dataclasses import replace

    alpha, v0 = 4.0, np.array([1.0, -0.5, 0.25])
    mesh = box_bcc((0.2, 0.1, 0.1), (0.0, 0.5, 0.0), 0.05, 0.15, seed=0)
    settings = SolverSettings(dt=DT, gravity=(0.0, 0.0, 0.0), cg_tol=1e-10, newton_tol=1e-10, cg_max_iters=2000)
    own = World(mesh, [replace(JELLY, rayleigh_alpha=alpha)], [], settings, FractureSettings(enabled=False),
                initial_velocity=np.tile(v0, (mesh.n_vertices, 1)), terms={"ground": GroundSettings(enabled=False)})
    try:
        for _ in range(10):
            own.step()
        v_own = own.body.nodes_numpy()["v"]
    finally:
        own.close()
    scene = _box_world(alpha, v0=v0)
    try:
        for _ in range(10):
            scene.step()
        assert np.allclose(v_own, scene.body.nodes_numpy()["v"], rtol=1e-12, atol=1e-14)
    finally:
        scene.close()
    half = mesh.X[mesh.T].mean(axis=1)[:, 0] > 0
    mesh.tet_material = half.astype(np.int32)
    two = World(mesh, [replace(JELLY, rayleigh_alpha=alpha), JELLY], [], settings, FractureSettings(enabled=False),
                terms={"ground": GroundSettings(enabled=False)})
    try:
        rate = two.terms["mass_damping"].node_rate.to_numpy()[: mesh.n_vertices]
    finally:
        two.close()
    tet_mass = JELLY.density * mesh.volumes()
    damped = np.zeros(mesh.n_vertices)
    total = np.zeros(mesh.n_vertices)
    for k in range(4):
        np.add.at(damped, mesh.T[:, k], tet_mass * (~half))
        np.add.at(total, mesh.T[:, k], tet_mass)
    assert rate == pytest.approx(alpha * damped / total, rel=1e-12)
    assert rate.min() == 0.0 and rate.max() == pytest.approx(alpha) and ((rate > 0) & (rate < alpha)).any()
