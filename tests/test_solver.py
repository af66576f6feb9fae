"""The implicit solver on small meshes: gradient and Hessian of the incremental potential by finite
differences, the patch test, stiff stability at dt = 5e-3, momentum conservation."""
import numpy as np
import pytest
from simkit import fixed_end, snh_cauchy, world

from fissure.sim.model.body import FREE
from fissure.sim.model.graph import LOCAL_EDGES
from fissure.sim.model.material import Material
from fissure.sim.terms.registry import GroundSettings


def _free_direction(w, seed):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(w.n_nodes, 3))
    d[w.body.nodes_numpy()["bc"] != FREE] = 0
    return d


def _deform(w, seed, scale):
    w.solver.begin_step(0.0)  # sets x~ (gravity included) and moves the free nodes there
    x = w.body.nodes_numpy()["x"] + scale * w.mean_edge_length * _free_direction(w, seed)
    w.body.set_positions(x)
    return x


def _energy_grad(w, x):
    w.body.set_positions(x)
    return w.solver.energy(), w.solver.gradient()


def test_gradient_of_incremental_potential_with_gravity_and_ground():
    size = (0.4, 0.1, 0.1)
    with world(size, constraints=[fixed_end(size)], gravity=(0.0, -9.81, 0.0), ground=GroundSettings(height=0.01)) as w:
        x = _deform(w, 1, 0.05)
        assert (x[:, 1] < 0.01).sum() > 10  # some nodes are in ground contact
        d = _free_direction(w, 2)
        h = 1e-7
        e_p, _ = _energy_grad(w, x + h * d)
        e_m, _ = _energy_grad(w, x - h * d)
        _, g = _energy_grad(w, x)
        fd = (e_p - e_m) / (2 * h)
        assert abs(fd) > 1.0
        assert np.sum(g * d) == pytest.approx(fd, rel=1e-6)


def test_hessian_product_is_the_gradient_derivative():
    size = (0.4, 0.1, 0.1)
    with world(size, constraints=[fixed_end(size)]) as w:
        x = _deform(w, 3, 0.02)
        w.solver.exact_hessian()  # (projection clamps near-zero twist modes)
        d = _free_direction(w, 4)
        h = 1e-6
        _, g_p = _energy_grad(w, x + h * d)
        _, g_m = _energy_grad(w, x - h * d)
        _, _ = _energy_grad(w, x)  # assemble at x: Hessian frame data for the product
        Hd = w.solver.hessian_product(d)
        fd = (g_p - g_m) / (2 * h)
        assert np.abs(Hd - fd).max() < 1e-6 * np.abs(fd).max()


def test_patch_test_uniform_stretch_gives_the_analytic_stress_everywhere():
    size = (0.3, 0.2, 0.2)
    F = np.array([[1.03, 0.01, 0.0], [0.0, 0.99, 0.02], [0.0, 0.0, 1.01]])
    soft = Material(E=1e6, nu=0.3, density=1e-3, strength=1e9)  # negligible inertia: a static solve
    with world(size, cell=0.05, material=soft, jitter=0.2) as w:
        X = w.mesh.X
        half = np.asarray(size) / 2
        on_surface = np.any(np.abs(np.abs(X) - half) < 1e-9, axis=1)
        nodes = w.body.nodes_numpy()
        bc = np.where(on_surface, 1, 0).astype(np.int32)
        w.body.set_bc(bc, np.zeros_like(X), np.full(len(X), np.inf))
        w.body.set_positions(np.where(on_surface[:, None], X @ F.T, X))
        for _ in range(2):
            w.step()
        x = w.body.nodes_numpy()["x"]
        assert (~on_surface).sum() > 20
        assert np.abs(x - X @ F.T).max() < 1e-9
        w.fracture.compute_stress(w.body.n_tets, w.fracture.n_edges)
        slot_stress = w.fracture.slot_stress.to_numpy()[: 6 * w.body.n_tets].reshape(-1, 6)
        sigma = snh_cauchy(F, *soft.lame)
        T = w.mesh.T
        d = x[T[:, LOCAL_EDGES[:, 1]]] - x[T[:, LOCAL_EDGES[:, 0]]]
        n = d / np.linalg.norm(d, axis=2, keepdims=True)
        expected = np.einsum("tei,ij,tej->te", n, sigma, n)
        assert np.abs(sigma).max() > 1e4
        assert np.allclose(slot_stress, expected, rtol=1e-8, atol=1e-6 * np.abs(sigma).max())
        del nodes


def test_stiff_cantilever_is_stable_at_dt_5ms():
    size = (0.4, 0.1, 0.1)
    steel_like = Material(E=1e10, nu=0.3, density=1e3, strength=1e12)
    with world(size, material=steel_like, constraints=[fixed_end(size)], gravity=(0.0, -9.81, 0.0),
               cg_tol=1e-6, newton_tol=1e-6, dt=5e-3) as w:
        mass = w.body.nodes_numpy()["mass"]
        y0 = w.body.nodes_numpy()["x"][:, 1]
        energies = []
        for _ in range(100):
            w.step()
            nodes = w.body.nodes_numpy()
            kinetic = 0.5 * np.sum(mass * np.sum(nodes["v"] ** 2, axis=1))
            potential = np.sum(mass * 9.81 * (nodes["x"][:, 1] - y0))
            energies.append(kinetic + potential + w.solver.elastic_energy())
        nodes = w.body.nodes_numpy()
        assert np.all(np.isfinite(nodes["x"]))
        assert np.abs(nodes["v"]).max() < 1e-2
        # backward Euler only dissipates: total energy never rises above its start (0)
        assert max(energies) <= 1e-9
        # the tip sags by about the static cantilever deflection q L^4 / (8 E I)
        q = 1e3 * 9.81 * 0.1 * 0.1
        static = q * 0.4**4 / (8 * 1e10 * 0.1**4 / 12)
        tip = nodes["x"][w.mesh.X[:, 0] > 0.19, 1] - y0[w.mesh.X[:, 0] > 0.19]
        assert -tip.mean() == pytest.approx(static, rel=0.3)


def test_free_body_conserves_momentum():
    with world((0.3, 0.1, 0.1), cg_tol=1e-10, newton_tol=1e-10) as w:
        X = w.mesh.X
        v0 = np.cross([0.0, 0.0, 2.0], X) + [0.5, -0.2, 0.1] + 0.3 * X[:, [1, 2, 0]]
        w.body.set_velocities(v0)
        mass = w.body.nodes_numpy()["mass"]
        p0 = mass @ v0
        for _ in range(10):
            w.step()
        v = w.body.nodes_numpy()["v"]
        assert np.abs(v - v0).max() > 1e-3  # it deforms
        assert np.allclose(mass @ v, p0, atol=1e-9 * np.abs(p0).max())


def test_blow_up_stops_with_the_step_and_time():
    from fissure.sim.errors import BlowUp

    with world((0.2, 0.1, 0.1)) as w:
        w.step()
        v = w.body.nodes_numpy()["v"]
        v[3] = np.nan
        w.body.set_velocities(v)
        with pytest.raises(BlowUp, match=r"step 1 \(t = 0\.0100 s\): the Newton system is not finite"):
            w.step()


def test_a_tangled_tet_stops_the_run_with_where_and_when_even_if_nothing_moves():
    """A tet whose elastic rest shape collapsed (as unbounded plastic flow can leave it) holds an
    energy density no material holds; the bar is held everywhere, so no node moves and the speed
    guard sees nothing, but the step stops and names the tet and its place."""
    from fissure.sim.errors import BlowUp
    from fissure.sim.world import Constraint

    size = (0.4, 0.1, 0.1)
    with world(size, constraints=[Constraint("fixed", (-1, -1, -1), (1, 1, 1))]) as w:
        w.step()
        assert w.solver.peak_energy_density() < 1e-6  # at rest
        Binv = w.body.Binv.to_numpy()
        Binv[7] *= 30.0  # rest shape shrunk thirty times: F = 30 R
        w.body.Binv.from_numpy(Binv)
        centre = w.body.nodes_numpy()["x"][w.body.tets_numpy()[7]].mean(axis=0)
        where = r"\(" + ", ".join(f"{c:.3g}" for c in centre).replace(".", r"\.") + r"\)"
        with pytest.raises(BlowUp, match=r"step 1 \(t = 0\.0100 s\): tet 7 at " + where + " m holds an elastic energy density above"):
            w.step()


def test_line_search_refuses_an_uphill_direction_and_leaves_x_alone():
    from fissure.sim.solver.line_search import STUCK

    size = (0.4, 0.1, 0.1)
    with world(size, constraints=[fixed_end(size)]) as w:
        x = _deform(w, 5, 0.02)
        e0, g = _energy_grad(w, x)
        step = g / np.abs(g).max() * 0.05 * w.mean_edge_length
        assert w.solver.line_search_along(step) == STUCK  # uphill
        assert np.array_equal(w.body.nodes_numpy()["x"], x.astype(w.body.nodes_numpy()["x"].dtype))
        assert w.solver.energy() == e0
        assert w.solver.line_search_along(-step) > 0  # downhill is accepted
        assert w.solver.energy() < e0


@pytest.mark.parametrize("fail_all", [False, True])
def test_a_step_redone_in_halves_counts_by_the_halves_that_it_keeps(monkeypatch, fail_all):
    """A step whose whole-dt Newton solve misses its tolerance is solved again as two halves; the
    halves' end state is the one kept, so the step is unconverged only if a kept part is."""
    from fissure.sim.solver.newton import MAX_STEP_SPLITS

    with world((0.2, 0.1, 0.1), gravity=(0.0, -9.81, 0.0)) as w:
        solver = w.solver
        real_newton = solver._newton
        dts = []

        def newton(refresh=False):
            stats, stuck = real_newton(refresh)
            dts.append(solver.inertia.dt[None])
            if fail_all or len(dts) == 1:  # the whole-dt solve (or every solve) misses
                stats.converged = False
            return stats, stuck

        monkeypatch.setattr(solver, "_newton", newton)
        w.step()
        dt = solver.settings.dt
        if fail_all:  # every part split again, down to MAX_STEP_SPLITS halvings
            def tried(step, depth):
                return [step] + ([] if depth == MAX_STEP_SPLITS else 2 * tried(step / 2, depth + 1))

            assert dts == pytest.approx(tried(dt, 0)) and min(dts) == pytest.approx(dt / 8)
        else:
            assert dts == pytest.approx([dt, dt / 2, dt / 2])
        assert solver.substepped_steps == 1
        assert solver.unconverged_steps == int(fail_all)


def test_a_node_too_fast_stops_the_run_with_where_it_is_and_where_it_was_at_rest():
    """(the message said only when: 'node speed 2e+03 m/s exceeds 1000 m/s')"""
    from fissure.sim.errors import BlowUp

    with world(size=(0.2, 0.1, 0.1), gravity=(0.0, -9.81, 0.0), max_speed=1e-3) as w:
        with pytest.raises(BlowUp) as err:
            w.step()
        nodes = w.body.nodes_numpy(("x", "v", "rest"))
    i = int(np.argmax(np.linalg.norm(nodes["v"], axis=1)))
    x, rest = nodes["x"][i], nodes["rest"][i]
    assert str(err.value) == (f"step 0 (t = 0.0050 s): node {i} at ({x[0]:.3g}, {x[1]:.3g}, {x[2]:.3g}) m "
                              f"(at rest ({rest[0]:.3g}, {rest[1]:.3g}, {rest[2]:.3g}) m) moves at "
                              f"{np.linalg.norm(nodes['v'][i]):.3g} m/s, above 0.001 m/s")
