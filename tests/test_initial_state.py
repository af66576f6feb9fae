"""An object's initial motion ([[objects]] initial_velocity, initial_angular_velocity): the node
velocities it sets and the rigid turn that follows."""
import numpy as np
import pytest

BAR = (0.4, 0.1, 0.1)

SCENE = """[scene]
gravity = [0, 0, 0]
dt = 0.005
[materials.m]
E = 1e6
nu = 0.3
density = 1e3
strength = 1e9
[[objects]]
material = "m"
size = [0.3, 0.2, 0.1]
center = [0.5, 1.0, 0.0]
cell_size = 0.05
initial_velocity = [0.2, 0, 0]
initial_angular_velocity = [0, 0, 3.0]
[ground]
enabled = false
[fracture]
enabled = false
[solver]
integrator = "newmark"
newton_tol = 1e-8
cg_tol = 1e-8
"""


def _turn_about_z(X, x, mass, c):
    """The centre of mass now and the angle about z of the rotation that best maps X - c onto x
    about it (Kabsch, mass-weighted)."""
    m = mass[:, None]
    centre = (x * m).sum(axis=0) / m.sum()
    U, _, Vt = np.linalg.svd(((X - c) * m).T @ (x - centre))
    R = (U @ Vt).T
    return centre, float(np.arctan2(R[1, 0], R[0, 0]))


def test_a_spun_object_starts_with_v0_plus_w_cross_r_and_turns_by_w_t(load):
    """v = v0 + w x (X - c) about the centre of mass c (here the box's centre); stepped freely
    with Newmark, the box has turned by w t after 0.25 s (0.75 rad) within 0.1 %, its centre moved
    by v0 t, and its angular momentum about its centre stayed I w within 1e-4."""
    from fissure.app.build.inputs import build_inputs, build_world

    spec = load(SCENE)
    inputs = build_inputs(spec)
    X = inputs.mesh.X
    c = np.array([0.5, 1.0, 0.0])
    w = np.array([0.0, 0.0, 3.0])
    assert inputs.initial_velocity == pytest.approx(np.array([0.2, 0, 0]) + np.cross(w, X - c), abs=1e-12)
    world = build_world(spec, inputs)
    try:
        mass = world.body.nodes_numpy(("mass",))["mass"]
        spin = mass @ np.cross(X - c, inputs.initial_velocity)  # I w about c
        steps = 50
        for _ in range(steps):
            world.step()
        nodes = world.body.nodes_numpy(("x", "v"))
    finally:
        world.close()
    t = steps * 0.005
    centre, angle = _turn_about_z(X, nodes["x"], mass, c)
    assert centre == pytest.approx(c + [0.2 * t, 0, 0], abs=1e-6)
    assert angle == pytest.approx(3.0 * t, rel=1e-3)
    now = mass @ np.cross(nodes["x"] - centre, nodes["v"])
    assert np.abs(now - spin).max() < 1e-4 * np.linalg.norm(spin)


def test_a_spin_without_motion_leaves_the_velocities_as_they_were(load):
    from fissure.app.build.inputs import build_inputs

    spec = load(SCENE.replace("initial_angular_velocity = [0, 0, 3.0]\n", ""))
    assert np.all(build_inputs(spec).initial_velocity == [0.2, 0.0, 0.0])


def test_a_path_moves_its_region_through_its_keyframes_and_reports_them():
    """[[constraints]] path: the held nodes are exactly at X + d(t) after every step, d linear
    between keyframes (zero before the first, held after the last); the constraint reports d(t)
    as its displacement."""
    from simkit import end_region, fixed_end, world

    lo, hi = end_region(BAR, +1)
    path = ((0.02, 0.004, 0.0, 0.0), (0.05, 0.004, -0.006, 0.003))
    from fissure.sim.model.constraints import Constraint

    grip = Constraint("kinematic", lo, hi, path=path, name="grip")
    dt = 5e-3
    with world(BAR, dt=dt, constraints=[fixed_end(BAR), grip], newton_tol=1e-6, cg_tol=1e-6) as w:
        X = w.body.nodes_numpy(("x",))["x"]
        held = X[:, 0] > BAR[0] / 2 - 1e-6
        for k in range(1, 15):
            w.step()
            d = grip.displacement_at(k * dt)
            assert w.body.nodes_numpy(("x",))["x"][held] == pytest.approx(X[held] + d, abs=1e-12)
            assert w.measures()["constraints"][1].displacement == pytest.approx(d, abs=1e-15)
    assert grip.displacement_at(0.01) == pytest.approx([0.002, 0, 0])
    assert grip.displacement_at(0.035) == pytest.approx([0.004, -0.003, 0.0015])
    assert grip.displacement_at(1.0) == pytest.approx([0.004, -0.006, 0.003])


@pytest.mark.parametrize("extra, message", [
    ("path = [[0.1, 0.01, 0, 0]]\nvelocity = [0.1, 0, 0]\n", "constraints[0].velocity = [0.1, 0, 0]: give a path"),
    ("path = [[0, 0.01, 0, 0]]\n", "constraints[0].path"),
    ("path = [[0.2, 0.01, 0, 0], [0.1, 0, 0, 0]]\n", "times must be >= 0 and increase"),
])
def test_a_bad_path_is_one_line_naming_it(load, extra, message):
    from fissure.app.errors import UserError

    text = ('[materials.m]\nE = 1e6\nnu = 0.3\ndensity = 1e3\nstrength = 1e4\n'
            '[[objects]]\nmaterial = "m"\nsize = [0.2, 0.1, 0.1]\ncell_size = 0.05\n'
            '[[constraints]]\ntype = "kinematic"\nregion_min = [0.09, -1, -1]\nregion_max = [1, 1, 1]\n' + extra)
    with pytest.raises(UserError, match=message.replace("[", r"\[").replace("]", r"\]").replace(".", r"\.")):
        load(text)
