"""The logs (assets/scenes/log_dry.toml, log_wet.toml): one set-up, a kerfed log between
two steel plates pulled apart across its grain, with stronger wood next to the plates. The dry log
splits at once along its grain, through its axis, into two halves that each run its whole length,
with few chips; the wet one (a tougher, plastic wood) flows from the first step, keeps a permanent
set, needs several times the dry log's opening before its halves part, also through its axis, and
tears more raggedly. Each steps its quick preset in process, stopping a few steps after the split."""
import numpy as np
import pytest
from helpers import scene_world

pytestmark = pytest.mark.xdist_group("test_scenes_logs")  # its module fixtures are built in one worker

SPEED = 0.02  # m/s: the lifted plate's speed in both scene files (checked below)
AXIS_Y = 0.3  # m: the log's axis (its `center`), in the kerfs' mid-plane
CELL = 0.04   # m: the quick preset's cell size (checked below)


def _split(scene, max_steps=40, after=2):
    """Step the quick preset until the log has come apart (sim.world's separated_at: the largest
    piece holds under 95 % of the tets), then `after` steps more. Returns what the tests measure."""
    from fissure.sim.fracture import topology

    spec, inputs, w = scene_world(scene, "quick")
    try:
        assert spec.objects[0].cell_size == CELL and tuple(spec.objects[0].center)[1] == AXIS_Y
        lift = next(c for c in spec.constraints if c.name == "lift")
        assert tuple(lift.velocity) == (0.0, SPEED, 0.0)
        m = w.body.n_tets
        wood = inputs.mesh.tet_material[:m] == list(spec.materials).index("wood")
        plastic_first = None
        while w.step_index < max_steps and (w.separated_at is None or w.step_index < w.separated_at[0] + after):
            w.step()
            if plastic_first is None:
                plastic_first = w.plastic.plastic_tets(m) if w.plastic.active else 0
        frag = topology.fragments(w.graph, w.face_separated)
        Fp = w.plastic.plastic_deformation(m) if w.plastic.active else np.tile(np.eye(3), (m, 1, 1))
        solid = ~w.fracture.failed_mask()[:m]
        return {"sep_step": None if w.separated_at is None else w.separated_at[0], "frag": frag, "wood": wood,
                "X": inputs.mesh.X, "T": inputs.mesh.T, "graph": w.graph, "plastic_first": plastic_first,
                "set": np.linalg.norm(Fp - np.eye(3), axis=(1, 2)), "solid": solid, "n_tets": m}
    finally:
        w.close()


@pytest.fixture(scope="module")
def dry():
    return _split("log_dry")


def _halves(r):
    """The two largest pieces: their tets, the area (rest space, m^2) of the crack between them, the
    area-weighted share of its faces whose normal is within 20 degrees of perpendicular to the
    log's axis (x): faces along the grain, and the median rest height (y) of its faces' centroids."""
    sizes = np.bincount(r["frag"])
    a, b = np.argsort(sizes)[::-1][:2]
    ft = r["graph"].face_tets
    inner = ft[:, 1] >= 0
    fa, fb = r["frag"][ft[:, 0]], r["frag"][np.maximum(ft[:, 1], 0)]
    between = inner & (((fa == a) & (fb == b)) | ((fa == b) & (fb == a)))
    P = r["X"][r["graph"].faces[between]]
    n = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    area = 0.5 * np.linalg.norm(n, axis=1)
    along = area[np.abs(n[:, 0]) / (2 * area) < np.sin(np.radians(20))].sum() / area.sum()
    return (r["frag"] == a, r["frag"] == b), area.sum(), along, float(np.median(P[:, :, 1].mean(axis=1)))


def test_the_dry_log_splits_at_once_along_its_grain_through_its_axis_into_two_long_halves(dry):
    # brittle: apart within 4 steps, i.e. at most 0.4 mm of opening (the lifted plate moves 0.1 mm a
    # step; seed 0 parts at step 1, seeds 1 and 2 at steps 3 and 4)
    assert dry["sep_step"] is not None and dry["sep_step"] <= 4, dry["sep_step"]
    (h1, h2), _, along, y = _halves(dry)
    # through the axis and the kerfs (not next to a plate, whose edge is like a tensile test's grip:
    # the plates start 1.5 cells above and below the axis)
    assert abs(y - AXIS_Y) < 0.5 * CELL, y
    centroids = dry["X"][dry["T"]].mean(axis=1)
    length = np.ptp(dry["X"][:, 0])
    for h in (h1, h2):  # each half runs the whole log, end to end
        assert np.ptp(centroids[h, 0]) > 0.9 * length
        assert h.sum() > 0.3 * dry["n_tets"]
    # the crack between them lies along the grain: most of its faces' normals are across the axis
    # (the rest are the mesh's faces at 45 degrees to it, where the crack steps between layers)
    assert along > 0.8, along
    # few chips: the two halves hold nearly all of the log (seeds 0-2: 100 %, 97 %, 97 %)
    assert (h1.sum() + h2.sum()) > 0.95 * dry["n_tets"]
    assert dry["plastic_first"] == 0 and dry["set"].max() == 0.0  # dry wood does not flow


def test_the_wet_log_flows_keeps_a_set_and_needs_far_more_opening_to_split(dry):
    wet = _split("log_wet")
    wood = wet["wood"]
    # it yields in the first step, most of its wood, and keeps a permanent set (det F_p = 1 flow)
    assert wet["plastic_first"] > 0.5 * wood.sum(), (wet["plastic_first"], wood.sum())
    solid_wood = wood & wet["solid"]
    assert np.mean(wet["set"][solid_wood] > 1e-4) > 0.5, np.percentile(wet["set"][solid_wood], [10, 50, 90])
    # tougher: it parts only after at least three times the dry log's opening
    assert wet["sep_step"] is not None, "the wet log never came apart"
    assert wet["sep_step"] >= 3 * dry["sep_step"], (wet["sep_step"], dry["sep_step"])
    # it too ends in two long halves split through its axis, but its crack is rougher: less of it
    # along the grain's plane (more on the mesh's 45-degree faces, stepping between layers; the dry
    # log's redistribution rounds run its crack on within a step, the wet log's tear does not)
    (h1, h2), _, along, y = _halves(wet)
    _, _, dry_along, _ = _halves(dry)
    assert abs(y - AXIS_Y) < 0.5 * CELL, y
    centroids = wet["X"][wet["T"]].mean(axis=1)
    length = np.ptp(wet["X"][:, 0])
    assert all(np.ptp(centroids[h, 0]) > 0.9 * length for h in (h1, h2))
    assert all(h.sum() > 0.3 * wet["n_tets"] for h in (h1, h2))
    assert (h1.sum() + h2.sum()) > 0.95 * wet["n_tets"]
    assert 0.45 < along < dry_along - 0.2, (along, dry_along)


@pytest.mark.parametrize("scene", ["log_dry", "log_wet"])
def test_full_presets_follow_table_2(scene):
    """Table 2's logs: dt 5e-3 s, density 1e3, Y 1e10 Pa, nu 0.45 (the steel plates share them, so
    they change no stress); the tet count (142.5k) is checked by `fissure check` (docs/scenes.md)."""
    from fissure.app.scene.load import load_scene

    spec = load_scene(scene).with_overrides(preset="full")
    assert spec.dt == 5e-3
    for m in spec.materials.values():
        assert (m.E, m.nu, m.density) == (1e10, 0.45, 1e3)
