"""Plastic flow (Mandal et al. 2022 suppl. Sec. 5, sim.plasticity): none below yield, a permanent
set after yield (none when elastic), det F_p = 1, hardening raises the stress for further flow
(by time, the paper's, or by plastic strain: yield + H eps_p whatever the rate),
the flow never adds energy, and fracture still works on plastic tets."""
import numpy as np
import pytest
from simkit import world

from fissure.app.run.tet_file import von_mises
from fissure.sim.model.body import FIXED, FREE, KINEMATIC
from fissure.sim.model.material import Material

E = 1e6
YIELD = 2e4  # Pa: a uniaxial strain of 2 % reaches it


def _metal(**kw):
    return Material(**{"E": E, "nu": 0.3, "density": 1e3, "strength": 1e12, "yield_stress": YIELD, **kw})


def _stretch(w, strain):
    """Every node at the affine uniaxial stretch along x (lateral contraction nu strain)."""
    F = np.diag([1.0 + strain, 1.0 - 0.3 * strain, 1.0 - 0.3 * strain])
    w.body.set_positions(w.mesh.X @ F.T)


def test_no_flow_below_yield_and_flow_above_it_returns_to_the_yield_surface():
    with world(material=_metal()) as w:
        m = w.body.n_tets
        binv = w.body.Binv.to_numpy()[:m]
        _stretch(w, 0.015)  # sigma = E * 0.015 = 1.5e4 < yield
        assert w.plastic.flow(m, 5e-3) == 0
        assert np.array_equal(w.body.Binv.to_numpy()[:m], binv) and w.plastic.plastic_tets(m) == 0
        _stretch(w, 0.05)  # 5e4 > yield: every tet flows, back to ~the yield stress
        assert w.plastic.flow(m, 5e-3) == m
        Fp = w.plastic.plastic_deformation(m)
        assert np.abs(np.linalg.det(Fp) - 1.0).max() < 1e-12
        Fe = np.einsum("ij,tjk->tik", np.diag([1.05, 1 - 0.015, 1 - 0.015]), np.linalg.inv(Fp))
        stretch_e = np.linalg.svd(Fe, compute_uv=False)
        # the elastic stretch left is about yield / E along the pull (first-order return)
        assert np.allclose(stretch_e.max(axis=1) - 1.0, YIELD / E, rtol=0.25)


def _pull_and_release(material, steps_pull=40, steps_rest=160):
    """A bar fixed at one end, its other end pulled to 6 % strain and let go; returns its
    length change after it settled (light and stiff: it settles in a few dozen steps)."""
    size = (0.4, 0.1, 0.1)
    with world(size, material=material, cg_tol=1e-7, newton_tol=1e-7) as w:
        X = w.mesh.X
        left, right = X[:, 0] < -0.2 + 1e-9, X[:, 0] > 0.2 - 1e-9
        v = 0.06 * 0.4 / (steps_pull * 5e-3)
        bc = np.where(left, FIXED, np.where(right, KINEMATIC, FREE)).astype(np.int32)
        vel = np.where(right[:, None], [v, 0.0, 0.0], 0.0)
        w.body.set_bc(bc, vel, np.where(right, steps_pull * 5e-3 - 1e-9, np.inf))
        for _ in range(steps_pull):
            w.step()
        pulled = w.body.nodes_numpy()["x"][right, 0].mean() - 0.2
        w.body.set_velocities(np.zeros((w.n_nodes, 3)))
        for _ in range(steps_rest):
            w.step()
        settled = w.body.nodes_numpy()
        assert np.abs(settled["v"]).max() < 1e-3 * v
        Fp = w.plastic.plastic_deformation(w.body.n_tets)
        return pulled, settled["x"][right, 0].mean() - 0.2, Fp, w.plastic.plastic_tets(w.body.n_tets)


def test_a_bar_pulled_past_yield_keeps_a_permanent_set_and_an_elastic_one_springs_back():
    pulled, set_plastic, Fp, plastic = _pull_and_release(_metal(density=10.0))
    assert pulled > 0.05 * 0.4
    assert set_plastic > 0.03 * 0.4 and plastic > 0  # most of the 6 % stays
    assert np.abs(np.linalg.det(Fp) - 1.0).max() < 1e-5  # after 200 steps of flow
    _, set_elastic, Fp_e, plastic_e = _pull_and_release(_metal(density=10.0, yield_stress=float("inf")))
    assert abs(set_elastic) < 1e-4 * 0.4 and plastic_e == 0
    assert np.array_equal(Fp_e, np.tile(np.eye(3), (len(Fp_e), 1, 1)))


def test_hardening_raises_the_stress_needed_for_further_flow():
    hard = _metal(hardening=20.0)  # K alpha after one flowing step at ~5e4 Pa: 20 * 5e-3 * 5e4 = 5e3 Pa
    with world(material=hard) as w:
        m = w.body.n_tets
        _stretch(w, 0.05)
        assert w.plastic.flow(m, 5e-3) == m  # first flow; alpha = dt sigma_vm > 0 everywhere
        alpha = w.plastic.alpha.to_numpy()[:m]
        assert np.all(alpha > 0)
        Binv = w.body.Binv.to_numpy()[:m]
        # a little more stretch: stress just above the plain yield stress but below the hardened one
        _stretch(w, 0.0505)
        w.fracture.compute_stress(m, w.fracture.n_edges)
        assert w.plastic.flow(m, 5e-3) == 0, "the hardened tets flowed below yield + K alpha"
        assert np.array_equal(w.body.Binv.to_numpy()[:m], Binv)
    with world(material=_metal()) as w:  # the same second stretch flows without hardening
        m = w.body.n_tets
        _stretch(w, 0.05)
        w.plastic.flow(m, 5e-3)
        _stretch(w, 0.0505)
        assert w.plastic.flow(m, 5e-3) == m


def test_strain_hardening_flows_to_yield_plus_modulus_times_plastic_strain():
    """Held at 5 % stretch and let flow until it stops, every tet ends on its hardened yield
    surface, sigma_vm = yield + H eps_p, with eps_p the von Mises norm of log F_p (a proportional
    path: one flow direction); the same stretch without H flows further, back to the yield stress.
    (flow_rate 1/2 approaches the surface from above: a full first-order return may overshoot it.)"""
    H = 2e5
    strains = {}
    for modulus in (H, 0.0):
        with world(material=_metal(hardening_modulus=modulus, flow_rate=0.5)) as w:
            m = w.body.n_tets
            _stretch(w, 0.05)
            for _ in range(40):
                w.plastic.flow(m, 5e-3)
            eps_p = w.plastic.plastic_strain.to_numpy()[:m]
            sigma = von_mises(w.tet_stresses())
            assert np.allclose(sigma, YIELD + modulus * eps_p, rtol=2e-3)
            log_fp = np.log(np.linalg.svd(w.plastic.plastic_deformation(m), compute_uv=False))
            assert np.allclose(eps_p, np.sqrt(2.0 / 3.0) * np.linalg.norm(log_fp, axis=1), rtol=1e-3)
            strains[modulus] = eps_p.mean()
    assert 0.5 * strains[0.0] < strains[H] < 0.95 * strains[0.0]


PULL_H = 1e5  # E / 10


def _sets(material) -> dict:
    """{steps: (pulled strain, permanent set)} of _pull_and_release over 40 and 80 steps."""
    L = 0.4
    out = {}
    for steps in (40, 80):
        pulled, kept, _, _ = _pull_and_release(material, steps_pull=steps)
        out[steps] = (pulled / L, kept / L)
    return out


def test_strain_hardening_is_rate_independent_and_sets_the_tension_rule():
    """A bar pulled past yield and let go keeps eps_p = (eps - yield / E) / (1 + H / E) of its
    strain eps (linear hardening in tension), whether pulled over 40 steps or 80."""
    sets = _sets(_metal(density=10.0, hardening_modulus=PULL_H))
    for eps, kept in sets.values():
        rule = (eps - YIELD / E) / (1.0 + PULL_H / E)
        assert abs(kept - rule) < 0.05 * rule, (kept, rule)  # (the held end is not uniaxial: -3 %)
    assert abs(sets[40][1] - sets[80][1]) < 0.005 * sets[40][1]


@pytest.mark.slow
def test_strain_hardening_scales_the_set_and_time_hardening_depends_on_the_speed():
    """Relative to the same bar without hardening, H keeps 1 / (1 + H / E) of the set at both
    speeds (the held end's departure from uniaxial cancels); the paper's K does not: the slower
    pull flows over more steps and hardens more."""
    plain, hard = _sets(_metal(density=10.0)), _sets(_metal(density=10.0, hardening_modulus=PULL_H))
    for steps in (40, 80):
        assert abs(hard[steps][1] / plain[steps][1] - 1.0 / (1.0 + PULL_H / E)) < 0.02
    timed = _sets(_metal(density=10.0, hardening=20.0))
    assert timed[80][1] < 0.7 * timed[40][1]


def test_plastic_flow_never_raises_the_stored_energy():
    rng = np.random.default_rng(0)
    for material in (_metal(), _metal(fibre_stiffness=5.0, flow_rate=0.7)):
        fibre = None if material.fibre_stiffness == 0 else (1.0, 0.5, 0.0)
        with world(material=material, fibre=fibre) as w:
            m = w.body.n_tets
            for _ in range(5):
                F = np.eye(3) + 0.08 * rng.normal(size=(3, 3))
                w.body.set_positions(w.mesh.X @ F.T)
                before = w.solver.elastic_energy()
                flowed = w.plastic.flow(m, 5e-3)
                assert w.solver.elastic_energy() <= before * (1 + 1e-12)
                assert flowed > 0
            assert np.abs(np.linalg.det(w.plastic.plastic_deformation(m)) - 1.0).max() < 1e-10


def _pieces_held_at_both_ends(w) -> set:
    """The pieces that hold a fixed node and a pulled one (a tet a clamp held by a corner only
    may have been let go of as the crack ran along the clamp's edge: judge by the nodes now)."""
    frag = w.frame_state().tet_fragment
    T, bc = w.body.tets_numpy(), w.body.bc.to_numpy()[: w.n_nodes]
    held = (bc[T] == FIXED).any(axis=1)
    pulled = (bc[T] == KINEMATIC).any(axis=1)
    return set(frag[held]) & set(frag[pulled])


def test_plastic_tets_still_break_and_keep_their_state_through_node_splitting():
    """A hardening bar yields everywhere, its stress then rises with the hardening until edges
    break (perfectly plastic, K = 0, it would flow for ever below its strength), and it comes
    apart; node splitting keeps every tet's plastic state."""
    size = (0.4, 0.1, 0.1)
    hardening_metal = _metal(strength=6e4, weibull_shape=20.0, hardening=8.0)
    with world(size, material=hardening_metal, fracture=True, cg_tol=1e-6, newton_tol=1e-6) as w:
        X = w.mesh.X
        left, right = X[:, 0] < -0.2 + 1e-9, X[:, 0] > 0.2 - 1e-9
        w.body.set_bc(np.where(left, FIXED, np.where(right, KINEMATIC, FREE)).astype(np.int32),
                      np.where(right[:, None], [0.5, 0.0, 0.0], 0.0), np.full(len(X), np.inf))
        splits = 0
        for _ in range(80):
            n_before = w.n_nodes
            alpha = w.plastic.alpha.to_numpy()[: w.body.n_tets].copy()
            w.step()
            if w.n_nodes > n_before:
                splits += 1  # nodes split, tets did not: every tet's plastic state is still there
                assert np.all(w.plastic.alpha.to_numpy()[: w.body.n_tets] >= alpha)
            if not _pieces_held_at_both_ends(w):
                break
        state = w.frame_state()
        assert state.plastic_tets == w.body.n_tets, "the bar did not yield everywhere before breaking"
        assert splits > 0 and w.broken_edges > 0
        assert not _pieces_held_at_both_ends(w), "the bar did not come apart"
