"""An object's initial motion ([[objects]] initial_velocity, initial_angular_velocity): the node
velocities it sets and the rigid turn that follows."""
import numpy as np
import pytest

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
