"""LDEM explicit solver against physics: the bilinear bar law along a loading path (Kosteski et al. 2024 eqs.
13-15), elastic constants of a block, the P-wave speed, stability, energy balance, determinism."""
import math

import numpy as np
import pytest

from fissure.sim.errors import SimInputError
from fissure.sim.ldem import FRACTURE_AREA_RATIO, LdemMaterial, single_bar
from fissure.sim.ldem.analysis import peak_metrics
from fissure.sim.ldem.rigs import tension
from fissure.sim.ldem.run import RunSettings, fracture_energy_field, run_specimen
from fissure.sim.ldem.solver import Constraints, LdemSolver, Loading
from fissure.sim.ldem.stability import critical_dt

pytestmark = pytest.mark.xdist_group("test_ldem_solver")  # its module fixtures are built in one worker


def bilinear_reference(path, eps_p, k_r, ea):
    """Expected bar force along a strain path, written from Kosteski et al. 2024 Fig. 1b: the envelope
    F = EA eps up to eps_p, then EA eps_p (eps_r - eps)/(eps_r - eps_p); unloading and reloading
    along the secant to the origin of the largest strain reached; compression always EA eps."""
    eps_r = k_r * eps_p
    kmax, out = 0.0, []
    for eps in path:
        kmax = max(kmax, eps)
        if eps <= 0 or kmax <= eps_p:
            out.append(ea * eps)
        elif kmax >= eps_r:
            out.append(0.0)
        else:
            envelope = ea * eps_p * (eps_r - kmax) / (eps_r - eps_p)
            out.append(envelope * eps / kmax)
    return np.array(out)


@pytest.mark.parametrize("diagonal", [False, True])
def test_single_bar_follows_the_bilinear_law_and_dissipates_Gf_times_fracture_area(diagonal):
    mat = LdemMaterial()
    lat = single_bar(diagonal, mat)
    L0 = float(lat.bar_length()[0])
    A = float(lat.bar_area()[0])
    ea, k_r = mat.E * A, mat.k_r(L0)
    eps_p = mat.eps_p(mat.Gf_mean)
    e = lat.type_offset[lat.bar_type[0]] / np.linalg.norm(lat.type_offset[lat.bar_type[0]])
    drive = np.zeros((2, 3))
    drive[1] = e  # lambda is the bar's elongation
    cons = Constraints(np.zeros((2, 3)), drive, {"bar": (np.array([1]), e)})
    dt = 1e-7
    rate = 0.05 * eps_p * L0 / dt  # 20 steps per eps_p of strain
    solver = LdemSolver(lat, np.array([eps_p]), cons, Loading(dt=dt, damping=0.0, rate=rate))
    # load, unload, reload past the old maximum, compress, break, compress again, pull slackly
    targets = [3, 1.5, 6, -2, 1.1 * k_r, -1, 0.5]
    path, force, steady = [], [], []
    for target in targets:
        lam = solver.load_parameter()
        span = abs(target * eps_p * L0 - lam)
        speed = rate * (10.0 if span > 20 * eps_p * L0 else 1.0)  # long segments in coarser steps
        solver.set_rate(speed if target * eps_p * L0 > lam else -speed)
        n = int(round(span / (speed * dt)))
        for k in range(n):
            path.append(solver.load_parameter() / L0)
            solver.advance(1)
            force.append(solver.probes()["bar"])
            steady.append(k > 0)  # a segment's first step carries the node's velocity jump (inertia)
    path, force, steady = np.array(path), np.array(force), np.array(steady)
    expect = bilinear_reference(path, eps_p, k_r, ea)
    assert np.max(np.abs(force - expect)[steady]) < 1e-9 * ea * eps_p
    # the law's landmarks are on the path
    assert np.max(force[steady]) == pytest.approx(ea * eps_p, rel=1e-3)
    assert np.min(path[steady]) < -1.9 * eps_p and np.min(force[steady]) == pytest.approx(ea * np.min(path[steady]))
    assert np.any(steady & (path > 1.05 * k_r * eps_p) & (force == 0.0))  # broken: no tension
    # broken, back at a slack state: all the external work went into damage, G_f A* (eq. 14)
    en = solver.energies()
    assert en["ES"] == pytest.approx(0.0, abs=1e-12)
    assert en["UD"] == pytest.approx(mat.Gf_mean * FRACTURE_AREA_RATIO * A, rel=1e-9)
    assert en["W_ext"] == pytest.approx(mat.Gf_mean * FRACTURE_AREA_RATIO * A, rel=2e-3)


def test_undamaged_block_has_E_and_nu_within_1_percent():
    """A 4 x 12 x 4 block in uniaxial strain (every x, z held; continuum face areas), squeezed by
    1e-5 along y and relaxed to rest by heavy damping. The interior rows give C11 = sigma_yy /
    eps_yy, the reactions on the x faces give C12 = sigma_xx / eps_yy; then
    E = (C11 + 2 C12)(C11 - C12)/(C11 + C12) and nu = C12 / (C11 + C12)."""
    from fissure.sim.ldem.lattice import build_lattice

    mat = LdemMaterial()
    nx, ny = 4, 12
    lat = build_lattice((nx, ny, nx), mat, boundary_area="continuum", mass_rule="volume")
    g = lat.grid
    free = np.ones((lat.n_nodes, 3))
    free[:, [0, 2]] = 0.0
    drive = np.zeros((lat.n_nodes, 3))
    bottom, top = lat.nodes_where(1, 0), lat.nodes_where(1, 2 * ny)
    free[bottom, 1] = free[top, 1] = 0.0
    drive[top, 1] = -1.0
    # The x = 0 face's traction is taken up by its corner nodes and the first centre layer (x = 1,
    # which lacks its -x centre bar); sum both over module rows 4..8, end rows at half share.
    face = np.flatnonzero((g[:, 0] <= 1) & (g[:, 1] >= 8) & (g[:, 1] <= 16)).astype(np.int32)
    share = np.where((g[face, 1] == 8) | (g[face, 1] == 16), 0.5, 1.0)
    face_w = np.column_stack([-share, np.zeros(len(face)), np.zeros(len(face))])
    probes = {"top": (top, np.array([0.0, -1.0, 0.0])), "face_x": (face, face_w)}
    dt = 0.9 * critical_dt(lat)
    rate = 0.1 * ny * mat.L
    solver = LdemSolver(lat, np.full(lat.n_bars, 1.0), Constraints(free, drive, probes),
                        Loading(dt=dt, damping=3e5, rate=rate))
    solver.advance(int(1e-5 * ny * mat.L / (rate * dt)))
    solver.set_rate(0.0)
    solver.advance(2500)
    u = solver.displacement()
    rows = {r: u[g[:, 1] == r, 1].mean() for r in (8, 16)}
    eps_yy = (rows[16] - rows[8]) / (4 * mat.L)
    pr = solver.probes()
    a = nx * mat.L
    c11 = -pr["top"] / (a * a) / eps_yy
    c12 = pr["face_x"] / (a * 4 * mat.L) / eps_yy  # sigma_xx = -R_x / area on the x = 0 face
    E = (c11 + 2 * c12) * (c11 - c12) / (c11 + c12)
    nu = c12 / (c11 + c12)
    assert E == pytest.approx(mat.E, rel=0.01)
    assert nu == pytest.approx(0.25, rel=0.01)
    assert c11 == pytest.approx(1.2 * mat.E, rel=0.01)


def test_p_wave_speed_of_the_lattice():
    """A column held laterally (uniaxial strain) is pushed at its foot with a smooth velocity
    step: the front travels at sqrt((lambda + 2 mu) / rho) = sqrt(1.2 E / rho) at nu = 0.25."""
    mat = LdemMaterial()
    from fissure.sim.ldem.lattice import build_lattice

    lat = build_lattice((1, 80, 1), mat, boundary_area="continuum", mass_rule="volume")
    free = np.ones((lat.n_nodes, 3))
    free[:, [0, 2]] = 0.0
    drive = np.zeros((lat.n_nodes, 3))
    foot = lat.nodes_where(1, 0)
    free[foot, 1] = 0.0
    drive[foot, 1] = 1.0
    dt = 0.5 * critical_dt(lat)
    v0, t_ramp = 1e-3, 20 * mat.L / mat.c_p
    solver = LdemSolver(lat, np.full(lat.n_bars, 1.0), Constraints(free, drive),
                        Loading(dt=dt, damping=0.0, rate=v0, t_ramp=t_ramp))
    stations = {y: lat.nodes_where(1, 2 * y) for y in (20, 60)}
    arrival = {}
    prev = {y: 0.0 for y in stations}
    for k in range(int((t_ramp + 70 * mat.L / mat.c_p) / dt)):
        solver.advance(1)
        v = solver.velocity()[:, 1]
        for y, idx in stations.items():
            now = v[idx].mean()
            if y not in arrival and now >= 0.5 * v0:
                # velocities live at half steps: v(n - 1/2) is prev, v(n + 1/2) is now
                arrival[y] = (k + 0.5 - (now - 0.5 * v0) / (now - prev[y])) * dt
            prev[y] = now
    speed = 40 * mat.L / (arrival[60] - arrival[20])
    assert speed == pytest.approx(math.sqrt(1.2 * mat.E / mat.rho), rel=0.01)
    assert speed == pytest.approx(mat.c_p, rel=0.01)


def test_critical_step_separates_stable_from_unstable():
    """Free vibration from a random perturbation (all modes excited): energy stays put just below
    the computed critical step and explodes just above it."""
    lat = tension(50).lattice
    crit = critical_dt(lat)
    assert crit < lat.material.dt_cfl  # Kosteski et al. 2024 eq. 12 alone would not be stable here
    n = lat.n_nodes
    cons = Constraints(np.ones((n, 3)), np.zeros((n, 3)))
    u0 = np.random.default_rng(0).standard_normal((n, 3)) * 1e-9
    growth = {}
    for factor in (0.98, 1.03):
        s = LdemSolver(lat, np.full(lat.n_bars, 1.0), cons, Loading(dt=factor * crit, damping=0.0, rate=0.0))
        s.u.from_numpy(u0)
        s.advance(10)
        e0 = s.energies()
        s.advance(1500)
        e1 = s.energies()
        growth[factor] = (e1["ES"] + e1["EK"]) / (e0["ES"] + e0["EK"])
    assert growth[0.98] < 1.5
    assert growth[1.03] > 1e6


@pytest.fixture(scope="module")
def plate_runs():
    rig = tension(50)
    settings = RunSettings()
    out = []
    for seed in (1, 1, 2):
        rec = run_specimen(rig, fracture_energy_field(rig, 0.0015, seed), settings)
        out.append(rec)
    return rig, out


def test_energy_balance_closes_within_2_percent(plate_runs):
    rig, (rec, _, _) = plate_runs
    s = rec.samples
    total = s["EK"] + s["ES"] + s["UD"] + s["W_damp"]
    assert np.max(np.abs(s["W_ext"] - total)) < 0.02 * s["W_ext"][-1]
    m = peak_metrics(s, rig.area, rig.gauge)
    assert m["balance_error"] < 0.02
    # the run went to failure: most of the work is dissipated by damage at the end
    assert s["UD"][-1] > 0.9 * s["W_ext"][-1]
    assert s["stress"][-1] < 0.02 * m["sigma_u_MPa"] * 1e6
    assert m["eps_c"] > m["eps_u"] > 0


def test_same_seed_is_bit_identical_other_seed_differs(plate_runs):
    _, (a, b, c) = plate_runs
    for key in a.samples:
        assert np.array_equal(a.samples[key], b.samples[key]), key
    assert np.array_equal(a.kappa, b.kappa)
    assert not np.array_equal(a.samples["stress"][-50:], c.samples["stress"][-50:])


def test_serial_and_parallel_steps_agree_bit_for_bit():
    rig = tension(75)
    lat = rig.lattice
    Gf = fracture_energy_field(rig, 0.0015, 3)
    eps_p = lat.material.eps_p(Gf) * 0.3  # damage early
    out = []
    for serial_max in (10**9, 0):
        s = LdemSolver(lat, eps_p, rig.constraints, Loading(dt=5e-7, damping=1000.0, rate=rig.rate * 20),
                       serial_max_bars=serial_max)
        s.advance(203)
        out.append((s.displacement(), s.kappa(), s.energies()))
    assert np.array_equal(out[0][0], out[1][0])
    assert np.array_equal(out[0][1], out[1][1])
    assert out[0][2] == out[1][2]


def test_a_step_above_critical_stops_with_where_and_when():
    from fissure.sim.errors import BlowUp

    rig = tension(50)
    with pytest.raises(BlowUp, match=r"blow-up at step \d+ \(t = .* fastest node \d+ at"):
        run_specimen(rig, fracture_energy_field(rig, 0.0015, 1), RunSettings(dt=1.3 * critical_dt(rig.lattice)))


def test_bad_solver_inputs_raise():
    rig = tension(50)
    with pytest.raises(SimInputError):
        LdemSolver(rig.lattice, np.ones(3), rig.constraints, Loading(dt=1e-7, damping=0.0, rate=1.0))
    with pytest.raises(SimInputError):
        LdemSolver(rig.lattice, np.ones(rig.lattice.n_bars), rig.constraints, Loading(dt=-1.0, damping=0.0, rate=1.0))
