"""The metal and fibre scenes (assets/scenes/gold_pure, gold_alloy, slab_anisotropic):
each shows its material's behaviour, measured from a World run of the scene's own file in
process (its `golden` preset, stopped once the behaviour has shown), and the bend angle of
app.run.bend that summary.json reports."""

import numpy as np
import pytest
from helpers import crack_measures, scene_world

# -- the bend angle (app.run.bend) ---------------------------------------------------------------------

def _bent(X, angle_deg, length):
    """Rest positions X of a bar along x (from -length/2 to length/2) bent in the x-y plane by
    `angle_deg` in all, as a uniform arc (the mid-plane y = 0 keeps its length), then moved and
    turned rigidly."""
    theta = np.radians(angle_deg)
    kappa = theta / length
    s, y = X[:, 0], X[:, 1]
    r = 1.0 / kappa - y
    phi = s * kappa
    bent = np.column_stack([r * np.sin(phi), 1.0 / kappa - r * np.cos(phi), X[:, 2]])
    c, sn = np.cos(0.7), np.sin(0.7)
    turn = np.array([[c, 0.0, sn], [0.0, 1.0, 0.0], [-sn, 0.0, c]])
    return bent @ turn.T + [0.3, -1.0, 2.0]


@pytest.mark.parametrize("angle", [0.0, 10.0, 45.0, 90.0, 150.0])
def test_a_bar_bent_by_a_known_angle_reports_that_angle(angle):
    from fissure.app.run.bend import bend_angle

    rng = np.random.default_rng(0)
    X = rng.uniform([-0.15, -0.014, -0.015], [0.15, 0.014, 0.015], size=(4000, 3))
    x = _bent(X, max(angle, 1e-9), 0.3)
    # bent as one arc, each 5 cm end segment is itself curved: its best-fitting rotation is about
    # that of its middle, so the two axes meet at the bend less the arc one segment spans
    span = angle * 0.05 / 0.3
    assert bend_angle(X, x, "x", 0.05) == pytest.approx(angle - span, abs=0.1 + 0.001 * angle)
    # bent only between its end segments (its ends straight, the bend in the middle 20 cm, here
    # a kink), the bar reports exactly the angle it was bent by, wherever it was moved to
    x = X.copy()
    t = np.radians(angle / 2)
    for side in (-1, 1):
        part = side * X[:, 0] >= 0.1
        rot = np.array([[np.cos(t), side * np.sin(t), 0], [-side * np.sin(t), np.cos(t), 0], [0, 0, 1]])
        x[part] = (X[part] - [side * 0.1, 0, 0]) @ rot.T + [side * 0.1, 0, 0]
    c, sn = np.cos(1.1), np.sin(1.1)
    x = x @ np.array([[1.0, 0.0, 0.0], [0.0, c, -sn], [0.0, sn, c]]).T + [1.0, 2.0, 3.0]
    assert bend_angle(X, x, "x", 0.05) == pytest.approx(angle, abs=1e-6)


def test_the_bend_angle_needs_end_segments():
    from fissure.app.run.bend import bend_angle

    X = np.random.default_rng(1).uniform(-0.1, 0.1, size=(50, 3))
    with pytest.raises(ValueError, match="end_length"):
        bend_angle(X, X, "x", 0.15)  # the two segments overlap


# -- gold: pure bends far, the alloy cracks early ----------------------------------------------------

def _first_crack(scene: str, max_steps: int = 160):
    """Bend the scene's bar until a face separates; (bend angle then, steps, plastic tets)."""
    from fissure.app.run.bend import BendTracker

    spec, _inputs, world = scene_world(scene)
    tracker = BendTracker(spec.measure.bend_axis, spec.measure.bend_end_length)
    try:
        for _ in range(max_steps):
            world.step()
            tracker.after_step(world)
            if tracker.first_crack:
                break
        plastic = world.frame_state().plastic_tets
    finally:
        world.close()
    assert tracker.first_crack, f"{scene}: no crack in {max_steps} steps"
    return tracker.first_crack["angle"], tracker.first_crack["step"], plastic


def test_pure_gold_bends_much_further_than_the_alloy_before_it_cracks():
    """The same bar, bent the same way (golden preset: 1,320 tets): pure gold flows (most of the
    bar has yielded) and reaches a large bend before its first crack; the harder gold-copper
    alloy, with its copper inclusions, cracks after a few degrees."""
    pure, pure_steps, pure_plastic = _first_crack("gold_pure")
    alloy, alloy_steps, _ = _first_crack("gold_alloy")
    assert pure > 60.0 and alloy < 25.0 and pure > 3.0 * alloy, (pure, alloy)
    assert pure_steps > 3 * alloy_steps and pure_plastic > 500, (pure_steps, alloy_steps, pure_plastic)


# -- the anisotropic slab: the crack follows the fibres ----------------------------------------------

def test_the_anisotropic_slab_splits_along_its_fibres_not_across_the_pull():
    """Pulled along x with fibres at 45 degrees in its plane (quick preset, 3,788 tets: the golden
    preset's 950 crumble instead of splitting), the slab comes apart in two along a crack from
    its notch whose main direction in the slab's plane, 12 cm or more from the hinge and the grip
    (tests/helpers crack_measures, as tests/test_fibre.py measures its plate), lies nearer the
    fibres (45 degrees to the pull) than across the pull (90), and most of whose faces lie within
    20 degrees of the fibres' plane (measured: 48 degrees, 84 %; f32 CLI run)."""
    spec, _inputs, world = scene_world("slab_anisotropic", "quick")
    fibre = np.array([1.0, 0.0, 1.0]) / np.sqrt(2.0)
    try:
        for step in range(120):
            world.step()
            if step % 8 == 7:
                pieces = np.sort(np.bincount(world.frame_state().tet_fragment))[::-1]
                if len(pieces) > 1 and pieces[1] > 0.2 * world.mesh.n_tets:
                    break
        state = world.frame_state()
    finally:
        world.close()
    assert len(pieces) > 1 and pieces[1] > 0.2 * state.tet_fragment.size, "the slab did not come apart"
    tri = state.rest[state.triangles[state.crack]]
    angle, share = crack_measures(tri, fibre, keep=np.abs(tri.mean(axis=1)[:, 0]) < 0.3)
    assert abs(angle - 45.0) < abs(angle - 90.0) and share > 0.7, (angle, share)
