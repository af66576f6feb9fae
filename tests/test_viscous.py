"""The viscous tet term (material key rayleigh_beta; sim.terms.elastic.viscous): its gradient and
Hessian by finite differences, the damping ratio beta w / 2 of a ringing bar, rigid motion left
alone, and none of it in the stored elastic energy."""
import numpy as np
import pytest
from simkit import RUBBER, fixed_end, potential_derivatives, ringing_bar, world

from fissure.sim.model.material import Material

pytestmark = pytest.mark.xdist_group("test_viscous")  # one worker compiles its law's kernels

BAR = (0.4, 0.1, 0.1)


def _damped(beta: float) -> Material:
    return Material(E=RUBBER.E, nu=RUBBER.nu, density=RUBBER.density, strength=RUBBER.strength,
                    weibull_shape=RUBBER.weibull_shape, rayleigh_beta=beta)


def test_the_viscous_potential_has_the_gradient_and_hessian_it_says():
    """At a perturbed state a step away from x_n: the gradient against central differences of the
    step's potential, the exact Hessian's product against differences of the gradient."""
    with world(BAR, material=_damped(2e-3), constraints=[fixed_end(BAR)], dt=5e-3) as w:
        slope, fd_slope, Hd, fd, x = potential_derivatives(w, seed=3)  # (x_n: the rest shape)
        assert slope == pytest.approx(fd_slope, rel=1e-6)
        assert np.abs(Hd - fd).max() < 1e-6 * np.abs(fd).max()
        stored = w.solver.elastic_energy()
    with world(BAR, constraints=[fixed_end(BAR)], dt=5e-3) as plain:
        plain.solver.begin_step(0.0)
        plain.body.set_positions(x)
        assert stored == pytest.approx(plain.solver.elastic_energy(), rel=1e-12)  # dissipation is not stored


def _ringing_energy(beta: float, dt: float, steps: int) -> np.ndarray:
    """Kinetic plus stored energy per step of the free bar in its first axial mode, Newmark."""
    return ringing_bar(steps, BAR, material=_damped(beta), dt=dt, integrator="newmark")[1]


def test_a_ringing_bar_is_damped_by_the_ratio_beta_w_over_2():
    """The bar's 38.6 Hz axial mode (Newmark keeps it undamped) with beta = 4.1e-4 s: zeta = beta w
    / 2 = 0.05, so its energy falls as exp(-2 zeta w t), to 9 % in 0.1 s; within 10 %."""
    w_mode = 2 * np.pi * 38.6
    beta = 2 * 0.05 / w_mode
    energy = _ringing_energy(beta, 1e-3, 100)
    rate = -np.polyfit(np.arange(len(energy)) * 1e-3, np.log(energy), 1)[0]
    assert rate == pytest.approx(2 * 0.05 * w_mode, rel=0.1)


@pytest.mark.slow
def test_a_spinning_body_is_not_damped():
    """A free box turning rigidly keeps its kinetic energy with a large beta as without it."""
    def spin(beta):
        with world((0.2, 0.2, 0.2), material=_damped(beta), dt=5e-3, integrator="newmark") as w:
            X = w.body.nodes_numpy(("x",))["x"]
            w.body.set_velocities(np.cross([0.0, 0.0, 2.0], X))
            for _ in range(20):
                w.step()
            return w.measures()["energy"]["kinetic"]

    assert spin(0.05) == pytest.approx(spin(0.0), rel=1e-3)
