"""What an engineer reads off a run (sim.world.measures, app.run.curves): a constraint's reaction
against the weight it holds, against the stress in a pulled bar and against its other end; the
energies against Clapeyron's theorem and backward Euler's free fall in closed form; the momentum
balance of every step."""
import numpy as np
from simkit import end_region, fixed_end, pulled_end, snh_cauchy, world

from fissure.sim.model.constraints import Constraint
from fissure.sim.model.material import Material

SIZE = (0.4, 0.1, 0.1)
G = 9.81


def _masses(w):
    return w.body.nodes_numpy(("mass",))["mass"].astype(np.float64)


def test_a_hanging_bar_s_hold_carries_its_weight_and_every_step_balances_momentum():
    """A bar hanging from its +x end (gravity along -x): R + M g = dP/dt of every step, exactly
    backward Euler's balance (sum over the free nodes of m (v' - v) / dt = forces); once still,
    the hold carries the weight M g, and the bar's elastic energy is half the work gravity did
    (Clapeyron's theorem for a linear elastic body under dead load: U = -dV_gravity / 2)."""
    with world(SIZE, constraints=[fixed_end(SIZE, side=1)], gravity=(-G, 0.0, 0.0), dt=0.01) as w:
        M = _masses(w).sum()
        first = w.measures()
        p = first["momentum"]["linear"]
        for _ in range(40):
            w.step()
            now = w.measures()
            force = now["constraints"][0].force
            dpdt = (now["momentum"]["linear"] - p) / 0.01
            assert np.allclose(force + [-M * G, 0.0, 0.0], dpdt, atol=1e-6 * M * G), (force, dpdt)
            p = now["momentum"]["linear"]
        hold = now["constraints"][0]
        assert abs(hold.force[0] / (M * G) - 1.0) < 1e-6 and np.abs(hold.force[1:]).max() < 1e-3 * M * G
        assert hold.nodes > 0 and np.allclose(hold.displacement, 0.0)
        energy = now["energy"]
        assert energy["kinetic"] < 1e-6 * energy["elastic"]
        dropped = energy["gravity"] - first["energy"]["gravity"]
        assert abs(energy["elastic"] / (-0.5 * dropped) - 1.0) < 0.01, (energy, dropped)


def _stress_force(w, material) -> float:
    """F = integral of sigma_xx over the bar / its current length (a bar loaded at its ends)."""
    mu = material.E / (2 * (1 + material.nu))
    lam = material.E * material.nu / ((1 + material.nu) * (1 - 2 * material.nu))
    x = w.body.x.to_numpy()[: w.n_nodes].astype(np.float64)
    T = w.body.tets_numpy()
    Ds = np.stack([x[T[:, i]] - x[T[:, 0]] for i in (1, 2, 3)], axis=2)
    F = Ds @ w.body.Binv.to_numpy()[: len(T)]
    sxx = np.array([snh_cauchy(Fi, mu, lam)[0, 0] for Fi in F])
    return float((sxx * np.linalg.det(Ds) / 6).sum() / np.ptp(x[:, 0]))


def test_a_slowly_pulled_bar_is_held_by_equal_and_opposite_forces_equal_to_the_stress_in_it():
    """Pulled along +x at its +x end, held at its -x end, slowly (inertia a 1e-4 share): the grip
    pulls with the bar's force (the stress integral, computed apart), the hold with its opposite,
    and the grip's displacement is its velocity times the time."""
    material = Material(E=1e6, nu=0.3, density=1e3, strength=1e9)
    pull = 0.02
    cons = [fixed_end(SIZE), pulled_end(SIZE, (pull, 0.0, 0.0))]
    with world(SIZE, material=material, constraints=cons, dt=0.02) as w:
        for _ in range(10):
            w.step()
        hold, grip = w.measures()["constraints"]
        axial = _stress_force(w, material)
    assert axial > 0.0
    assert abs(grip.force[0] / axial - 1.0) < 0.01, (grip.force, axial)
    assert abs(hold.force[0] / -axial - 1.0) < 0.01, (hold.force, axial)
    assert np.allclose(grip.displacement, [10 * 0.02 * pull, 0.0, 0.0])
    # pulled straight, no bending: what moment there is comes from the jittered mesh's held nodes,
    # whose centroid lies 0.5 mm off the bar's axis
    assert np.abs(grip.moment).max() < 0.01 * axial * SIZE[1]


def test_a_twisted_bar_is_held_by_equal_and_opposite_torques_along_its_axis():
    """Turned slowly about its axis at +x, held at -x: the grip's moment on the bar points along
    the turn (+x), the hold's against it, equal within 1 %, and the grip's rotation is w t."""
    omega = (0.05, 0.0, 0.0)
    cons = [fixed_end(SIZE), Constraint("kinematic", *end_region(SIZE, 1),
                                        angular_velocity=omega, pivot=(SIZE[0] / 2, 0.0, 0.0))]
    with world(SIZE, constraints=cons, dt=0.02) as w:
        for _ in range(10):
            w.step()
        hold, grip = w.measures()["constraints"]
    assert grip.moment[0] > 0.0 and abs(hold.moment[0] / -grip.moment[0] - 1.0) < 0.01, (hold.moment, grip.moment)
    assert np.abs(grip.moment[1:]).max() < 1e-2 * grip.moment[0]
    assert np.allclose(grip.rotation, [10 * 0.02 * 0.05, 0.0, 0.0])


def test_a_falling_body_s_energy_and_momentum_follow_backward_euler_in_closed_form():
    """Free fall from rest, nothing held: P_n = M n dt g, and backward Euler loses M (dt g)^2 / 2
    of kinetic plus gravitational energy a step (v' = v + dt g, x' = x + dt v')."""
    dt = 0.01
    with world(SIZE, gravity=(0.0, -G, 0.0), dt=dt) as w:
        M = _masses(w).sum()
        start = w.measures()
        for _ in range(12):
            w.step()
        now = w.measures()
    assert now["constraints"] == []
    assert np.allclose(now["momentum"]["linear"], [0.0, -M * 12 * dt * G, 0.0], rtol=1e-9, atol=1e-9 * M)
    total = {k: v["energy"]["kinetic"] + v["energy"]["gravity"] for k, v in (("start", start), ("now", now))}
    assert abs(total["now"] - total["start"] + 12 * M * (dt * G) ** 2 / 2) < 1e-6 * M * (dt * G) ** 2
    assert now["energy"]["elastic"] < 1e-9 * now["energy"]["kinetic"]


def test_a_slowly_pulled_elastic_bar_stores_the_work_its_grip_does():
    """Pulled slowly (inertia and backward Euler's damping small), the grip's work goes into
    elastic energy: what is dissipated is under 2 % of it, the hold does none, and the work is
    the force-displacement curve's area (trapezoids over the frames' records)."""
    material = Material(E=1e6, nu=0.3, density=1e3, strength=1e9)
    cons = [fixed_end(SIZE), pulled_end(SIZE, (0.02, 0.0, 0.0))]
    with world(SIZE, material=material, constraints=cons, dt=0.02) as w:
        force, stretch = [0.0], [0.0]
        for _ in range(10):
            w.step()
            grip = w.measures()["constraints"][1]
            force.append(grip.force[0])
            stretch.append(grip.displacement[0])
        now = w.measures()
    hold, grip = now["constraints"]
    energy = now["energy"]
    assert hold.work == 0.0 and grip.work > 0.0 and energy["work"] == grip.work
    assert abs(energy["elastic"] / grip.work - 1.0) < 0.02 and 0.0 <= energy["dissipated"] < 0.02 * grip.work, energy
    area = float(np.sum(0.5 * (np.array(force[1:]) + force[:-1]) * np.diff(stretch)))
    assert abs(area / grip.work - 1.0) < 1e-6, (area, grip.work)


def test_a_bar_under_a_sudden_dead_load_dissipates_what_it_stores():
    """Gravity switched on at rest: the bar swings past its static stretch and backward Euler's
    damping settles it. At rest, of the work gravity did half is stored (Clapeyron) and the other
    half was dissipated: dissipated = elastic, with no work from the fixed hold."""
    with world(SIZE, constraints=[fixed_end(SIZE, side=1)], gravity=(-G, 0.0, 0.0), dt=0.01) as w:
        for _ in range(60):
            w.step()
        energy = w.measures()["energy"]
    assert energy["work"] == 0.0 and energy["kinetic"] < 1e-6 * energy["elastic"]
    assert abs(energy["dissipated"] / energy["elastic"] - 1.0) < 0.02, energy
