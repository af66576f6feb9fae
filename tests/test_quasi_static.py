"""[solver] quasi_static: every step solved to static equilibrium (inertia off, a vanishing
tether to the step's start): the answer does not depend on dt, the hold carries the weight, and a
step whose residual force is not small counts as unconverged."""
import numpy as np
import pytest
from simkit import RUBBER, fixed_end, world

BAR = (0.4, 0.1, 0.1)
G = (0.0, -9.81, 0.0)
STATIC = dict(gravity=G, quasi_static=True, newton_tol=1e-6, cg_tol=1e-6, newton_max_iters=40)


def _settled(dt: float, steps: int = 3, **settings):
    with world(BAR, dt=dt, constraints=[fixed_end(BAR)], **{**STATIC, **settings}) as w:
        stats = [w.step() for _ in range(steps)]
        nodes = w.body.nodes_numpy(("x", "v", "mass", "rest"))
        held = w.measures()["constraints"][0]
        residual = w.solver.static_residual()
    return nodes, held, stats, residual


def test_a_static_cantilever_under_its_weight_does_not_depend_on_dt_and_its_hold_carries_it():
    """At dt = 5 ms and 2 s the same positions (to round-off), no velocity, the hold's reaction
    its weight M g within 1e-6, the residual force below static_tol E h^2."""
    short, held, stats, residual = _settled(5e-3)
    long, _, _, _ = _settled(2.0)
    assert np.abs(short["x"] - long["x"]).max() < 1e-9
    assert np.abs(short["v"]).max() == 0.0
    weight = short["mass"].sum() * np.asarray(G)
    assert held.force == pytest.approx(-weight, abs=1e-6 * np.linalg.norm(weight))
    assert stats[-1].converged and residual < 1e-6 * RUBBER.E * 0.05**2
    tip = short["rest"][:, 0] > BAR[0] / 2 - 1e-6
    assert -0.04 < (short["x"] - short["rest"])[tip, 1].mean() < -0.02  # (beam theory 0.038 m; 2 cells through it lock)


def test_a_static_step_whose_residual_is_not_small_counts_as_unconverged():
    """The same settled cantilever asked for a residual below 1e-14 E h^2 (under what Newton's
    own tolerance leaves) reports its steps unconverged."""
    _, _, stats, _ = _settled(0.25, steps=2, static_tol=1e-14, newton_max_iters=4)
    assert not any(s.converged for s in stats)


def test_the_scene_key_turns_it_on(load):
    spec = load('[materials.m]\nE = 1e6\nnu = 0.3\ndensity = 1e3\nstrength = 1e4\n'
                '[[objects]]\nmaterial = "m"\nsize = [0.2, 0.1, 0.1]\ncell_size = 0.05\n'
                '[solver]\nquasi_static = true\nstatic_tol = 1e-5\n')
    assert spec.solver.quasi_static and spec.solver.static_tol == 1e-5
