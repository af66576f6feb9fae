"""Localisation: a bar pulled in tension snaps at its first break, the load falling as soon as the
crack starts, once the damage a step's breaks shed is redistributed within that step
(FractureSettings.redistribution_rounds, sim.world)."""
import dataclasses

import numpy as np
import pytest
from simkit import fixed_end, pulled_end, snh_cauchy, world

from fissure.sim.model.material import Material

SIZE = (0.5, 0.05, 0.05)
CELL = 0.025
# strength 2 MPa with hardly any scatter (Weibull shape 50): any cross-section could go first
BAR = Material(E=1e8, nu=0.3, density=1e3, strength=2e6, weibull_shape=50.0)
PULL = 0.2  # m/s: 0.2 % strain a step, a tenth of the failure strain
TAB = 0.05  # m of each end in the grips, three times as strong (a tensile test's tabs)


def _axial_force(w) -> float:
    """F = integral of sigma_xx over the bar / its current length (equilibrium of a bar loaded
    at its ends: int sigma_xx dV = F L)."""
    mu, lam = BAR.E / (2 * (1 + BAR.nu)), BAR.E * BAR.nu / ((1 + BAR.nu) * (1 - 2 * BAR.nu))
    x = w.body.x.to_numpy()[: w.n_nodes].astype(np.float64)
    T = w.body.tets_numpy()
    Ds = np.stack([x[T[:, i]] - x[T[:, 0]] for i in (1, 2, 3)], axis=2)
    F = Ds @ w.body.Binv.to_numpy()[: len(T)]
    sxx = np.array([snh_cauchy(Fi, mu, lam)[0, 0] for Fi in F]) * w.body.degradation_numpy()
    return float((sxx * np.linalg.det(Ds) / 6).sum() / np.ptp(x[:, 0]))


def _pull(rounds: int, max_steps: int = 30, reach: float = 0.0, **world_kw):
    """Pull the bar until some edge breaks and then three steps on; returns the force per step,
    the step of the first break, the midpoints of the edges it broke first (rounds = 0: those of
    the first break test alone), the final tet fragments and the separated faces' mid x."""
    cons = [fixed_end(SIZE), pulled_end(SIZE, (PULL, 0.0, 0.0))]
    with world(SIZE, cell=CELL, material=BAR, constraints=cons, fracture=True, cg_tol=1e-5, newton_tol=1e-4,
               cg_max_iters=1000, **world_kw) as w:
        w.fracture_settings = dataclasses.replace(w.fracture_settings, redistribution_rounds=rounds, round_reach=reach)
        mid = 0.5 * (w.mesh.X[w.graph.edges[:, 0]] + w.mesh.X[w.graph.edges[:, 1]])
        strength = w.fracture.strength.to_numpy()[: w.graph.n_edges].astype(np.float64)
        strength[np.abs(mid[:, 0]) > SIZE[0] / 2 - TAB] *= 3.0
        w.fracture.load(w.graph, strength)
        forces, first, first_step = [], None, None
        for k in range(max_steps):
            w.step()
            forces.append(_axial_force(w))
            broken = w.fracture.broken_mask()
            if first is None and broken.any():
                first, first_step = mid[broken], k
            if first_step is not None and k >= first_step + 3:
                break
        crack_x = w.mesh.X[w.graph.faces[w.face_separated]].mean(axis=1)[:, 0]
        return np.array(forces), first_step, first, w.frame_state().tet_fragment, crack_x, w.mesh.n_tets


def test_a_pulled_bar_snaps_at_its_first_break_and_the_load_falls_at_once():
    # without rounds: where the first edges break, and how the load goes on (for contrast)
    f0, step0, first, _frag0, _crack0, m = _pull(rounds=0)
    # the same bar (same strengths, same steps until the first break) with redistribution
    f1, step1, _first1, frag1, crack1, _m = _pull(rounds=60)
    assert step1 == step0  # nothing differs before an edge breaks
    peak = f1[:step1].max()
    assert f1[step1] < 0.02 * peak, f"the load only fell to {f1[step1] / peak:.0%} of the peak in the step the crack started"
    assert f0[step0] > 0.5 * f0[:step0].max()  # without redistribution the bar still held most of it
    sizes = np.sort(np.bincount(frag1))[::-1]
    assert sizes[0] + sizes[1] > 0.95 * m and sizes[1] > 0.1 * m, f"not a snap in two: pieces {sizes[:4]}"
    assert not np.any(sizes == 1), "one-tet chips"
    cut = np.median(crack1)
    assert np.abs(first[:, 0] - cut).min() < 2 * CELL, f"cut at x = {cut:.3f} m, first breaks at {np.round(first[:, 0], 3)}"


def test_rounds_solved_near_their_breaks_snap_the_bar_by_the_next_step():
    """round_reach = 0.15 m (6 rings of tets): each round solves the nodes within it of its new breaks
    only, the rest of the bar held: it still snaps in two where its first break was, but the far
    field relaxes a step later, so the load has fallen by the step after the first break (and
    only partly in that step)."""
    f0, step0, first, _frag0, _crack0, m = _pull(rounds=0)
    f1, step1, _first1, frag1, crack1, _m = _pull(rounds=60, reach=0.15)
    peak = f1[:step1].max()
    assert step1 == step0 and f1[step1] < 0.5 * peak and f1[step1 + 1] < 0.02 * peak
    sizes = np.sort(np.bincount(frag1))[::-1]
    assert sizes[0] + sizes[1] > 0.95 * m and sizes[1] > 0.1 * m, f"not a snap in two: pieces {sizes[:4]}"
    assert np.abs(first[:, 0] - np.median(crack1)).min() < 2 * CELL


def test_solving_a_converged_step_again_with_nothing_changed_leaves_it_where_it_was():
    """The redistribution rounds' re-solve (ImplicitEuler.redo) minimises the same incremental
    potential from where the step ended: with no tet weakened it stays put, and the velocity it
    leaves is the step's own (x - x_n) / dt."""
    size = (0.4, 0.1, 0.1)
    cons = [fixed_end(size), pulled_end(size, (0.5, 0.0, 0.0))]
    with world(size, constraints=cons) as w:
        for _ in range(3):
            w.step()
        x, v = w.body.nodes_numpy()["x"], w.body.nodes_numpy()["v"]
        w.solver.redo(2)
        assert np.abs(w.body.nodes_numpy()["x"] - x).max() < 1e-6 * w.mean_edge_length
        assert np.abs(w.body.nodes_numpy()["v"] - v).max() < 1e-6


@pytest.mark.slow
def test_the_principal_load_rule_fails_a_bar_at_its_strength_on_any_lattice():
    """The bar's largest mean stress before it snaps, over its strength: with `faces` it depends on
    the lattice (unjittered, no crack path across the bar opens before 1.78 times the strength;
    jittered, 1.1), with `principal` it is the same on both and below the strength (its weakest
    edges, Weibull 50, are 0.85 of the mean; a step adds 0.1 of the strength)."""
    area = SIZE[1] * SIZE[2]
    peaks = {}
    for rule in ("faces", "principal"):
        for jitter in (0.0, 0.15):
            forces, first_step, *_ = _pull(rounds=60, load_rule=rule, jitter=jitter)
            peaks[rule, jitter] = forces[:first_step].max() / area / BAR.strength
    assert abs(peaks["principal", 0.0] - peaks["principal", 0.15]) < 0.02, peaks
    assert 0.7 < peaks["principal", 0.0] < 1.0 and peaks["faces", 0.0] > 1.5, peaks
