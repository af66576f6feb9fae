"""[[loads]] (sim.terms.loads): a traction patch test, a point load's reaction, the work the loads
do in the energy balance, and the scene keys' errors."""
import numpy as np
import pytest
from simkit import RUBBER, end_region, fixed_end

from fissure.sim.model.mesh import box_bcc
from fissure.sim.solver import SolverSettings
from fissure.sim.model.mesh import outer_faces
from fissure.sim.terms.load_spec import Load, nodal_forces
from fissure.sim.terms.registry import GroundSettings
from fissure.sim.world import FractureSettings, World

pytestmark = pytest.mark.xdist_group("test_loads")  # one worker compiles the solver with the loads term

BAR = (0.4, 0.1, 0.1)
STATIC = dict(dt=1.0, gravity=(0.0, 0.0, 0.0), cg_tol=1e-10, newton_tol=1e-10, cg_max_iters=4000)


def _traction(side: int, value) -> Load:
    lo, hi = end_region(BAR, side, 1e-6)
    return Load(type="traction", traction=tuple(value), region_min=tuple(np.add(lo, -1e-9)), region_max=hi)


def _static_world(mesh, constraints, loads):
    """dt = 1 s: the inertia weight m / dt^2 is 1e-6 of the stiffness, so a step solves the
    static problem; no ground, no gravity."""
    return World(mesh, [RUBBER], constraints, SolverSettings(**STATIC), FractureSettings(enabled=False), seed=0,
                 terms={"ground": GroundSettings(enabled=False), "loads": tuple(loads)})


def test_a_traction_puts_its_resultant_on_the_faces_it_covers_a_third_to_each_corner():
    mesh = box_bcc(BAR, (0.0, 0.0, 0.0), 0.05, 0.15, seed=1)
    f = nodal_forces(mesh.X, mesh.T, [_traction(+1, (250.0, -40.0, 0.0))])
    end_area = BAR[1] * BAR[2]
    assert f.sum(axis=0) == pytest.approx([250.0 * end_area, -40.0 * end_area, 0.0], rel=1e-12, abs=1e-12)
    loaded = np.flatnonzero(np.abs(f).sum(axis=1) > 0)
    assert np.all(mesh.X[loaded, 0] > BAR[0] / 2 - 1e-6)
    faces = outer_faces(mesh.T)
    assert len(faces) > 0 and np.all(np.isin(loaded, faces))


def test_a_free_bar_pulled_by_opposite_tractions_is_in_uniform_uniaxial_stress():
    """The patch test: equal and opposite tractions T on the ends of a free bar of jittered tets
    give every tet the same strain, eps_xx = T / E and eps_yy = eps_zz = -nu T / E (small strain:
    T / E = 1e-4), and the same stress, sigma_xx = T, whatever the tets' shapes."""
    T = 100.0
    mesh = box_bcc(BAR, (0.0, 0.0, 0.0), 0.05, 0.25, seed=4)
    w = _static_world(mesh, [], [_traction(+1, (T, 0.0, 0.0)), _traction(-1, (-T, 0.0, 0.0))])
    try:
        for _ in range(2):
            w.step()
        x = w.body.nodes_numpy(("x",))["x"]
        tets = w.body.tets_numpy()
        stress = w.tet_state().stress
    finally:
        w.close()
    uniaxial = np.zeros((3, 3))
    uniaxial[0, 0] = T
    assert np.abs(stress - uniaxial).max() < 0.02 * T  # (every tet carries the traction, Cauchy)
    X = mesh.X
    Dm = np.stack([X[tets[:, k]] - X[tets[:, 0]] for k in (1, 2, 3)], axis=2)
    Ds = np.stack([x[tets[:, k]] - x[tets[:, 0]] for k in (1, 2, 3)], axis=2)
    F = Ds @ np.linalg.inv(Dm)
    strain = 0.5 * (F + np.transpose(F, (0, 2, 1))) - np.eye(3)
    expected = T / RUBBER.E * np.diag([1.0, -RUBBER.nu, -RUBBER.nu])
    assert np.abs(strain - expected).max() < 0.02 * T / RUBBER.E


def test_a_held_bar_under_a_point_load_is_held_by_that_force_and_its_moment():
    """A cantilever with a point load at its free end's centre: at equilibrium the fixed end's
    reaction is minus the load, and its moment about the held face's centre minus the load's (the
    lever arm is the bar's length, deflected). The loads' work equals the elastic energy stored
    twice over (Clapeyron: a linear body under a dead load stores half the work)."""
    mesh = box_bcc(BAR, (0.0, 0.0, 0.0), 0.05, 0.15, seed=2)
    P = np.array([0.0, -2.0, 0.5])
    w = _static_world(mesh, [fixed_end(BAR)], [Load(type="point", force=tuple(P), at=(BAR[0] / 2, 0.0, 0.0))])
    try:
        for _ in range(3):
            w.step()
        m = w.measures()
        tip = w.body.nodes_numpy(("x",))["x"][int(np.argmin(np.linalg.norm(mesh.X - [BAR[0] / 2, 0, 0], axis=1)))]
    finally:
        w.close()
    (held,) = m["constraints"]
    assert held.force == pytest.approx(-P, abs=1e-5 * np.linalg.norm(P))
    assert held.moment == pytest.approx(-np.cross(tip - held.centre, P), rel=1e-5, abs=1e-6)
    energy = m["energy"]
    assert energy["work"] == pytest.approx(2 * energy["elastic"], rel=2e-3)
    assert energy["work"] > 0


@pytest.mark.parametrize("table, message", [
    ('type = "traction"\nregion_min = [0.15, -1, -1]\nregion_max = [1, 1, 1]\n', "loads[0].traction: is required"),
    ('type = "point"\nforce = [0, -1, 0]\n', "loads[0].at: is required"),
    ('type = "point"\nforce = [0, -1, 0]\nat = [0, 0, 0]\ntraction = [1, 0, 0]\n', 'only for type = "traction"'),
    ('type = "traction"\ntraction = [1, 0, 0]\nregion_min = [1, 1, 1]\nregion_max = [2, 2, 2]\n',
     "contains no boundary face"),
    ('type = "spring"\n', "loads[0].type"),
])
def test_a_bad_load_is_one_line_naming_it(tmp_path, table, message):
    from helpers import run_fissure

    scene = tmp_path / "bar.toml"
    scene.write_text('[materials.m]\nE = 1e6\nnu = 0.3\ndensity = 1e3\nstrength = 1e9\n'
                     '[[objects]]\nmaterial = "m"\nsize = [0.4, 0.1, 0.1]\ncell_size = 0.05\n'
                     '[[loads]]\n' + table)
    out = tmp_path / "out"
    done = run_fissure("run", scene, "--out", out, "--frames", "1")
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fissure: error:") and message in lines[0], lines
    assert not out.exists()
