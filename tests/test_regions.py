"""Multi-material objects: regions assign materials by tet centroid (the last region wins), a soft
core deforms more than the same place in a uniform box, and the frames show each material in its
own colour, carried by the fragment files."""
import numpy as np
import pytest

from fissure.sim.model.body import FIXED
from fissure.sim.model.material import Material
from fissure.sim.model.regions import Region, region_materials

STIFF = Material(E=1e6, nu=0.3, density=1e-3, strength=1e12)
SOFT = Material(E=1e5, nu=0.3, density=1e-3, strength=1e12)


def test_regions_pick_the_last_region_that_holds_a_centroid():
    points = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.0, 0.45, 0.0], [2.0, 2.0, 2.0]])
    regions = [Region(1, "box", center=(0.1, 0.0, 0.0), size=(0.6, 0.2, 0.2)),
               Region(2, "sphere", center=(0.0, 0.0, 0.0), radius=0.1),
               Region(3, "cylinder", center=(0.0, 0.0, 0.0), radius=0.05, axis=(0.0, 1.0, 0.0), height=1.0)]
    assert region_materials(points, 0, regions).tolist() == [3, 1, 3, 0]
    assert region_materials(points, 0, regions[:2]).tolist() == [2, 1, 0, 0]


def _core_strain(core_material):
    """Mean axial strain of the core tets (the middle fifth) of a bar clamped at both ends and
    stretched by 1 % (statically: negligible mass), and of the rest of it."""
    from fissure.sim.model.mesh import box_bcc
    from fissure.sim.solver import SolverSettings
    from fissure.sim.terms.registry import GroundSettings
    from fissure.sim.world import FractureSettings, World

    mesh = box_bcc((0.5, 0.1, 0.1), (0.0, 0.0, 0.0), 0.05, 0.15, seed=0)
    core = np.abs(mesh.centroids()[:, 0]) < 0.05
    mesh.tet_material = core.astype(np.int32)
    settings = SolverSettings(gravity=(0.0, 0.0, 0.0), cg_tol=1e-10, newton_tol=1e-10,
                              newton_max_iters=20, cg_max_iters=2000)
    w = World(mesh, [STIFF, core_material], [], settings, FractureSettings(enabled=False),
              terms={"ground": GroundSettings(enabled=False)})
    try:
        X = mesh.X
        ends = np.abs(X[:, 0]) > 0.25 - 1e-9
        w.body.set_bc(np.where(ends, FIXED, 0).astype(np.int32), np.zeros_like(X), np.full(len(X), np.inf))
        x = X.copy()
        x[ends, 0] *= 1.01
        w.body.set_positions(x)
        for _ in range(2):
            w.step()
        x = w.body.nodes_numpy()["x"]
        T = mesh.T
        Dm = np.stack([X[T[:, k]] - X[T[:, 0]] for k in (1, 2, 3)], axis=2)
        Ds = np.stack([x[T[:, k]] - x[T[:, 0]] for k in (1, 2, 3)], axis=2)
        F = Ds @ np.linalg.inv(Dm)
        return F[core, 0, 0].mean() - 1.0, F[~core, 0, 0].mean() - 1.0
    finally:
        w.close()


def test_a_soft_core_deforms_more_than_the_same_place_in_a_uniform_bar():
    core_soft, rest_soft = _core_strain(SOFT)
    core_uniform, rest_uniform = _core_strain(STIFF)
    assert core_uniform == pytest.approx(0.01, rel=0.05) and rest_uniform == pytest.approx(0.01, rel=0.05)
    assert core_soft > 3 * core_uniform  # a fifth of the bar, ten times softer, takes most of the stretch ...
    assert rest_soft < 0.5 * rest_uniform  # ... and the stiff rest less


SCENE = """
[scene]
frames = 1
[materials.bread]
E = 1e6
nu = 0.3
density = 300
strength = 1e9
color = [0.9, 0.75, 0.4]
interior_color = [0.95, 0.9, 0.7]
[materials.meat]
E = 1e7
nu = 0.4
density = 1000
strength = 1e9
color = [0.6, 0.1, 0.1]
interior_color = [0.8, 0.2, 0.25]
[[objects]]
material = "bread"
size = [0.6, 0.2, 0.2]
cell_size = 0.05
[[objects.regions]]
material = "meat"
shape = "box"
center = [0.2, 0.0, 0.0]
size = [0.2, 0.3, 0.3]
[ground]
enabled = false
[camera]
position = [0.0, 0.0, 1.6]
[render]
res = [160, 120]
"""


def test_a_two_material_object_shows_both_materials_in_its_frames(tmp_path):
    from fissure.app.build.inputs import build_inputs
    from fissure.app.run.fragments import fragment_frame
    from fissure.app.run.render_settings import render_settings
    from fissure.app.scene.load import load_scene
    from fissure.render.fragfile import read_fragments, write_fragments
    from fissure.render.renderer import render_frame
    from fissure.sim.world import World

    (tmp_path / "loaf.toml").write_text(SCENE)
    spec = load_scene(str(tmp_path / "loaf.toml"))
    inputs = build_inputs(spec)
    ids = inputs.mesh.tet_material
    x = inputs.mesh.centroids()[:, 0]
    assert set(ids[x > 0.12]) == {1} and set(ids[x < 0.08]) == {0}  # the region takes the right end
    w = World(inputs.mesh, inputs.materials, inputs.constraints, inputs.solver, inputs.fracture)
    try:
        frame = fragment_frame(w.frame_state(), 0)
    finally:
        w.close()
    write_fragments(tmp_path / "0000.ply", frame)
    back = read_fragments(tmp_path / "0000.ply")
    assert set(back.face_material.tolist()) == {0, 1}
    # the meat's triangles are at the region's end
    assert back.positions[back.faces[back.face_material == 1], 0].min() > 0.09
    camera, light, style, res = render_settings(spec)
    image = render_frame(back, camera, light, style, res).astype(float)
    red = (image[..., 0] > 1.6 * image[..., 1]) & (image[..., 0] > 60)  # meat: red dominates
    bread = (image[..., 1] > 0.65 * image[..., 0]) & (image[..., 2] < 0.8 * image[..., 1]) & (image[..., 0] > 120)
    assert red.sum() > 200 and bread.sum() > 200, (red.sum(), bread.sum())
    assert np.mean(np.nonzero(red)[1]) > np.mean(np.nonzero(bread)[1])  # the meat is on the right (+x)


def test_a_region_that_holds_no_tet_and_a_fibrous_region_without_fibres_are_refused(tmp_path):
    from fissure.app.build.inputs import build_inputs
    from fissure.app.errors import UserError
    from fissure.app.scene.load import load_scene

    path = tmp_path / "loaf.toml"
    path.write_text(SCENE.replace("center = [0.2, 0.0, 0.0]", "center = [2.0, 0.0, 0.0]"))
    with pytest.raises(UserError, match=r"^objects\[0\] \(object0\): regions\[0\] \(box of meat\) contains no tet of "
                                        r"the object \(its center is relative to the object's center \[0.0, 0.0, 0.0\]\)$"):
        build_inputs(load_scene(str(path)))
    path.write_text(SCENE.replace("E = 1e7", "E = 1e7\nfibre_stiffness = 3"))
    with pytest.raises(UserError, match=r"loaf.toml: objects\[0\]: needs a fibre table: its material 'meat' has "
                                        r"fibre_stiffness = 3.0"):
        load_scene(str(path))
