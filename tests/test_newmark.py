"""The Newmark integrator ([solver] integrator = "newmark"; sim.terms.inertia): the exact parabola
of a free fall, a free vibration that keeps its energy where backward Euler's dies away, and the
state it carries through node splits, redistribution rounds and checkpoints."""
import numpy as np
import pytest
from helpers import checkpoint_round_trip, differing_keys
from simkit import NO_GROUND, fixed_end, pulled_end, ringing_bar, world

from fissure.sim.model.material import Material
from fissure.sim.model.mesh import box_bcc
from fissure.sim.solver import SolverSettings
from fissure.sim.world import FractureSettings, World

DT = 1e-3
BAR = (0.4, 0.1, 0.1)


def test_a_free_fall_lies_on_the_parabola_with_newmark_and_not_with_backward_euler():
    """Newmark's average acceleration is exact for a constant one: x_n = x_0 + v_0 t + g t^2 / 2,
    v_n = v_0 + g t, to round-off; backward Euler's x_n = x_0 + v_0 t + g dt^2 n (n + 1) / 2."""
    g, v0, n = np.array([0.0, -9.81, 0.0]), np.array([0.5, 2.0, 0.0]), 40
    for integrator in ("newmark", "backward_euler"):
        with world(gravity=tuple(g), dt=DT, integrator=integrator) as w:
            X = w.body.nodes_numpy(("x",))["x"]
            w.body.set_velocities(np.tile(v0, (len(X), 1)))
            for _ in range(n):
                w.step()
            nodes = w.body.nodes_numpy(("x", "v"))
            t = n * DT
            if integrator == "newmark":
                assert np.allclose(nodes["x"], X + v0 * t + 0.5 * g * t**2, rtol=0, atol=1e-10)
                assert np.allclose(nodes["v"], v0 + g * t, rtol=0, atol=1e-9)
            else:
                assert np.allclose(nodes["x"], X + v0 * t + g * DT**2 * n * (n + 1) / 2, rtol=0, atol=1e-10)


def _vibration_energies(integrator: str, steps: int = 100) -> np.ndarray:
    """Kinetic plus elastic energy, per step, of the free bar ringing in its first axial mode."""
    return ringing_bar(steps, BAR, dt=DT, integrator=integrator)[1]


def test_a_free_vibration_keeps_its_energy_with_newmark_and_loses_it_with_backward_euler():
    """The bar's first axial mode rings at c / 2L = 40 Hz (25 steps a period at dt = 1 ms), four
    periods. The trapezoidal rule keeps a linear system's energy exactly: at this small strain the
    energy stays within 0.5 % of its first value; backward Euler's damping ratio is about omega dt /
    2 = 0.12 here, and it loses most of it."""
    newmark = _vibration_energies("newmark")
    euler = _vibration_energies("backward_euler")
    assert np.abs(newmark / newmark[0] - 1).max() < 5e-3
    assert euler[-1] < 0.2 * euler[0]


def test_the_scene_key_chooses_the_integrator_and_refuses_others(load):
    spec = load('[materials.m]\nE = 1e6\nnu = 0.3\ndensity = 1e3\nstrength = 1e4\n'
                '[[objects]]\nmaterial = "m"\nsize = [0.2, 0.1, 0.1]\ncell_size = 0.05\n'
                '[solver]\nintegrator = "newmark"\n')
    assert spec.solver.integrator == "newmark"
    from fissure.app.errors import UserError

    with pytest.raises(UserError, match=r"solver.integrator = \"leapfrog\": "):
        load('[materials.m]\nE = 1e6\nnu = 0.3\ndensity = 1e3\nstrength = 1e4\n'
             '[[objects]]\nmaterial = "m"\nsize = [0.2, 0.1, 0.1]\ncell_size = 0.05\n'
             '[solver]\nintegrator = "leapfrog"\n')


def _tearing_bar(speed: float = 0.5):
    """A bar hinged and pulled until it tears, with the redistribution rounds (node splits within
    a step) and Newmark."""
    mesh = box_bcc(BAR, (0.0, 0.0, 0.0), 0.05, 0.15, seed=2)
    material = Material(E=1e6, nu=0.3, density=1e3, strength=4e4, weibull_shape=6.0)
    constraints = [fixed_end(BAR), pulled_end(BAR, (speed, 0.0, 0.0))]
    settings = SolverSettings(dt=5e-3, gravity=(0.0, 0.0, 0.0), integrator="newmark")
    return World(mesh, [material], constraints, settings, FractureSettings(enabled=True), seed=3,
                 terms={"ground": NO_GROUND})


def test_a_tear_with_newmark_resumes_from_a_checkpoint_bit_for_bit():
    """The accelerations are part of the state: a world restored mid-tear steps on to the same
    bytes as the one never stopped, through the splits after it."""
    stored, expected, got = checkpoint_round_trip(_tearing_bar, 6, 10)
    assert stored["body.a"].shape == stored["body.v"].shape and np.abs(stored["body.a"]).max() > 0
    assert int(expected["broken_edges"]) > int(stored["broken_edges"])  # it breaks on after the checkpoint
    assert int(expected["splits"]) > int(stored["splits"])
    assert differing_keys(expected, got) == []


@pytest.mark.slow
def test_a_free_vibration_keeps_its_energy_over_a_hundred_periods():
    """The same bar at dt = 5 ms (5 steps a period: backward Euler would keep nothing of it) for 100
    periods: within 1 %."""
    energies = ringing_bar(500, BAR, dt=5e-3, integrator="newmark")[1]
    assert np.abs(energies / energies[0] - 1).max() < 1e-2


def _cantilever_tip(integrator: str, dt: float, steps: int) -> np.ndarray:
    """The free end's mean vertical displacement, per step, of a bar clamped at -x and set
    swinging in its first bending mode (v_y = v0 (x / L)^2 from the clamp), no gravity."""
    with world(BAR, dt=dt, integrator=integrator, constraints=[fixed_end(BAR)]) as w:
        X = w.body.nodes_numpy(("x",))["x"]
        s = (X[:, 0] + BAR[0] / 2) / BAR[0]
        v = np.zeros_like(X)
        v[:, 1] = 0.05 * s**2
        w.body.set_velocities(v)
        tip = s > 1 - 1e-6
        out = []
        for _ in range(steps):
            w.step()
            out.append(w.body.nodes_numpy(("x",))["x"][tip, 1].mean())
    return np.array(out)


def _period_and_decay(y: np.ndarray, dt: float) -> tuple[float, float]:
    """Period from the upward zero crossings (interpolated) and amplitude kept per cycle from the
    successive maxima."""
    up = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    times = (up + -y[up] / (y[up + 1] - y[up])) * dt
    peaks = [y[a:b].max() for a, b in zip(up[:-1], up[1:])]
    return float(np.diff(times).mean()), float(np.mean(np.array(peaks[1:]) / np.array(peaks[:-1])))


@pytest.mark.slow
def test_the_cantilevers_period_and_decay_match_newmarks_theory():
    """For a mode of angular frequency w, Newmark's average acceleration keeps the amplitude and
    lengthens the period to 2 pi dt / (2 arctan(w dt / 2)). w is found from Newmark's period at
    dt = 1 ms; at 5 ms the period is within 2 % of the rule and the amplitude within 2 % a cycle.
    Backward Euler's amplification 1 / (1 + i w dt) would keep (1 + (w dt)^2)^(-pi / arctan(w dt))
    of the amplitude a cycle (0.71 here); this cantilever keeps less (0.55: measured 0.91, 0.79,
    0.55 against 0.93, 0.84, 0.71 at 1, 2.5 and 5 ms), so only that bound is asserted."""
    fine_period, _ = _period_and_decay(_cantilever_tip("newmark", 1e-3, 1200), 1e-3)
    w = 2.0 / 1e-3 * np.tan(np.pi * 1e-3 / fine_period)  # (Newmark's elongation undone)
    dt = 5e-3
    nm_period, nm_keep = _period_and_decay(_cantilever_tip("newmark", dt, 260), dt)
    _be_period, be_keep = _period_and_decay(_cantilever_tip("backward_euler", dt, 260), dt)
    assert nm_period == pytest.approx(np.pi * dt / np.arctan(w * dt / 2), rel=0.02)
    assert nm_keep > 0.98
    assert be_keep < (1 + (w * dt) ** 2) ** (-np.pi / np.arctan(w * dt))


def test_check_warns_that_newmark_below_gamma_0_7_is_not_robust_through_fracture(capsys):
    from fissure.app.build.inputs import NEWMARK_FRACTURE_WARNING
    from fissure.app.cli.main import main

    assert main(["check", "slab", "--set", "solver.integrator=newmark"]) == 0
    assert f"fissure: warning: {NEWMARK_FRACTURE_WARNING}" in capsys.readouterr().err.splitlines()
    assert main(["check", "slab", "--set", "solver.integrator=newmark", "--set", "solver.newmark_gamma=0.7"]) == 0
    assert "newmark" not in capsys.readouterr().err
    assert main(["check", "slab"]) == 0
    assert "newmark" not in capsys.readouterr().err


def newmark_amplification(omega_dt: float, gamma: float) -> tuple[float, float]:
    """|lambda| and arg(lambda) per step of Newmark's amplification matrix for x'' = -w^2 x with
    beta = (gamma + 1/2)^2 / 4 (Hughes 2000, sec. 9.1), on the state (x, dt v)."""
    beta = (gamma + 0.5) ** 2 / 4
    d = 1 + beta * omega_dt**2
    x_row = np.array([1 - (0.5 - beta) * omega_dt**2, 1.0]) / d
    v_row = np.array([-(1 - gamma) * omega_dt**2, 1.0]) - gamma * omega_dt**2 * x_row
    lam = np.linalg.eigvals(np.array([x_row, v_row]))
    return float(np.abs(lam).max()), float(np.abs(np.angle(lam)).max())


def _ringing(gamma: float, dt: float, steps: int) -> tuple[np.ndarray, np.ndarray]:
    return ringing_bar(steps, BAR, dt=dt, integrator="newmark", newmark_gamma=gamma)


def test_newmark_with_gamma_above_a_half_damps_the_bar_as_its_amplification_says():
    """gamma = 0.7: per step the mode's energy is multiplied by |lambda|^2 and its phase turns by
    arg(lambda). The bar's frequency is read from the phase (the kinetic energy peaks every half
    period) at dt = 1 ms; the amplification then predicts the energy's decay at 1 ms and at 5 ms
    (where it is 18 times faster per step) within 5 %."""
    kinetic, total = _ringing(0.7, 1e-3, 100)
    peaks = np.flatnonzero((kinetic[1:-1] > kinetic[:-2]) & (kinetic[1:-1] >= kinetic[2:])) + 1
    left, mid, right = kinetic[peaks - 1], kinetic[peaks], kinetic[peaks + 1]
    at = peaks + 0.5 * (left - right) / (left - 2 * mid + right)  # (parabola through the three)
    phase_per_step = np.pi / np.diff(at).mean()
    grid = np.linspace(0.05, 0.6, 2000)
    omega_dt = float(np.interp(phase_per_step, [newmark_amplification(o, 0.7)[1] for o in grid], grid))
    omega = omega_dt / 1e-3
    for dt, energy in ((1e-3, total), (5e-3, _ringing(0.7, 5e-3, 40)[1])):
        measured = np.log(energy[-1] / energy[0]) / (len(energy) - 1)
        rho, _ = newmark_amplification(omega * dt, 0.7)
        assert measured == pytest.approx(2 * np.log(rho), rel=0.05)
    assert 36 < omega / (2 * np.pi) < 42  # the first axial mode, c / 2L = 40 Hz


def _backward_euler_share(w, n: int) -> float:
    """Of the first n nodes (free ones), the share whose carried acceleration after one more step
    is backward Euler's (v_{n+1} - v_n) / dt (Newmark's is the mean of a_n and a_{n+1} for that)."""
    before = w.body.nodes_numpy(("v", "bc"))
    w.step()
    after = w.body.nodes_numpy(("v", "a"))
    free = before["bc"][:n] == 0
    euler = (after["v"][:n] - before["v"][:n]) / w.settings.dt
    close = np.all(np.isclose(after["a"][:n], euler, rtol=1e-6, atol=1e-6), axis=1)
    return float(close[free].mean())


def test_newmark_takes_the_step_after_breaks_by_backward_euler():
    """A step whose edges broke leaves its released energy to one backward Euler step (the
    next), whose carried acceleration is then backward Euler's; the steps before are Newmark's."""
    w = _tearing_bar(speed=0.05)
    try:
        quiet = None
        while w.broken_edges == 0:
            broken, n = w.broken_edges, w.body.n_nodes
            share = _backward_euler_share(w, n)
            if w.broken_edges == broken and w.step_index > 4:
                quiet = share
        assert quiet is not None and quiet < 0.05
        assert _backward_euler_share(w, w.body.n_nodes) > 0.95
    finally:
        w.close()
