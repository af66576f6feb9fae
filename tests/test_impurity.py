"""Impurity maps (sim.model.impurity, app.build.images): every projection maps a known image to known values,
images keep their precision and channels, bad images are refused in one line, the random graph is
seeded, and the slab with a band of impurity (Mandal et al. 2022 suppl. Fig. 4) tears at the band
with the random graph and not without it."""
import dataclasses

import cv2
import numpy as np
import pytest

from fissure.app.build.images import MAX_SIDE, channel_values, read_image, read_volume
from fissure.app.errors import UserError
from fissure.sim.model.impurity import Projection, gaussian_band, value_noise

LO, HI = (-0.5, -0.25, -0.1), (0.5, 0.25, 0.1)  # a box 1 x 0.5 x 0.2 m


def checkerboard(rows=4, cols=8):
    """rows x cols cells of 0 / 1, a pixel per cell (so cell centres are pixel centres)."""
    return ((np.arange(rows)[:, None] + np.arange(cols)[None, :]) % 2).astype(float)


def test_planar_views_put_the_image_where_the_docs_say():
    image = np.zeros((3, 5))
    image[0, 4] = 1.0  # top-right pixel
    # along y (top view): columns +x, rows +z: the top-right pixel is at (x max, z min)
    p = Projection("planar", "y", LO, HI)
    assert p.sample(image, [[0.5, 0.0, -0.1]])[0] == 1.0 and p.sample(image, [[-0.5, 0.0, 0.1]])[0] == 0.0
    # along z (front view): columns +x, rows down -y: top-right is (x max, y max)
    p = Projection("planar", "z", LO, HI)
    assert p.sample(image, [[0.5, 0.25, 0.0]])[0] == 1.0 and p.sample(image, [[0.5, -0.25, 0.0]])[0] == 0.0
    # along x (side view): columns +z, rows down -y: top-right is (z max, y max)
    p = Projection("planar", "x", LO, HI)
    assert p.sample(image, [[0.0, 0.25, 0.1]])[0] == 1.0 and p.sample(image, [[0.0, 0.25, -0.1]])[0] == 0.0
    # a vector axis equal to +z is the front view
    p = Projection("planar", (0.0, 0.0, 2.0), LO, HI)
    assert p.sample(image, [[0.5, 0.25, 0.0]])[0] == 1.0


def test_a_checkerboard_on_a_box_gives_the_cells_at_their_centres_and_blends_between():
    board = checkerboard()
    p = Projection("planar", "y", LO, HI)
    # cell (row i, col j) centre: x = -0.5 + j / 7, z = -0.1 + 0.2 i / 3
    i, j = np.meshgrid(np.arange(4), np.arange(8), indexing="ij")
    pts = np.stack([-0.5 + j.ravel() / 7, np.zeros(32), -0.1 + 0.2 * i.ravel() / 3], axis=1)
    assert np.array_equal(p.sample(board, pts), board.ravel())
    half = pts[:1] + [0.5 / 7, 0.0, 0.0]  # half way between two cells: bilinear
    assert p.sample(board, half)[0] == pytest.approx(0.5)


def test_a_ramp_on_a_cylinder_is_the_angle_and_rows_run_down_its_axis():
    ramp = np.tile(np.linspace(0.0, 1.0, 361), (11, 1))  # value = u = angle / 2 pi
    p = Projection("cylindrical", "y", LO, HI)
    angles = np.radians([10.0, 90.0, 200.0, 300.0])
    # the angle's zero is fixed by the axis (sim.model.impurity._perpendicular): for y it is +z ... x
    e1 = np.array([0.0, 0.0, 1.0])
    e1 = np.cross(e1, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross([0.0, 1.0, 0.0], e1)
    pts = 0.05 * (np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2)
    assert np.allclose(p.sample(ramp, pts), angles / (2 * np.pi), atol=1e-9)
    height = np.tile(np.linspace(0.0, 1.0, 11)[:, None], (1, 5))  # rows: 0 at the top (+y end)
    assert p.sample(height, [[0.05, 0.25, 0.0]])[0] == pytest.approx(0.0)
    assert p.sample(height, [[0.05, -0.25, 0.0]])[0] == pytest.approx(1.0)


def test_spherical_triplanar_and_volume_projections():
    lon = np.tile(np.linspace(0.0, 1.0, 361), (181, 1))
    lat = np.tile(np.linspace(0.0, 1.0, 181)[:, None], (1, 361))
    sph = Projection("spherical", "y", (-1, -1, -1), (1, 1, 1))
    assert sph.sample(lat, [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]) == pytest.approx([0.0, 0.5, 1.0])
    assert sph.sample(lon, [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]) == pytest.approx([0.0, 0.25])
    # triplanar: a point near the +x face sees the side view, near +y the top view
    image = np.zeros((3, 3))
    image[1, 2] = 1.0  # right-middle pixel
    tri = Projection("triplanar", "y", (-1, -1, -1), (1, 1, 1))
    side_of_x = tri.sample(image, [[0.95, 0.0, 0.95]])[0]  # side view: column +z -> right, row y = 0 -> middle
    assert side_of_x > 0.45
    assert tri.sample(image, [[0.0, 0.95, 0.0]])[0] < 0.05  # top view there: middle column, middle row
    # volume: slice k holds the value k / 3; sampled trilinearly along the axis
    stack = np.stack([np.full((4, 4), k / 3) for k in range(4)])
    vol = Projection("volume", "z", LO, HI)
    z = np.array([-0.1, -0.1 + 0.2 / 3, 0.0, 0.1])
    assert vol.sample(stack, np.stack([np.zeros(4), np.zeros(4), z], axis=1)) == pytest.approx([0.0, 1 / 3, 0.5, 1.0])


def test_procedural_band_and_noise():
    pts = np.array([[0.0, 0.0, 0.0], [0.05, 1.0, 2.0], [0.1, 0.0, 0.0]])
    assert gaussian_band(pts, (0.0, 0.0, 0.0), "x", 0.05) == pytest.approx([1.0, np.exp(-0.5), np.exp(-2.0)])
    rng = np.random.default_rng(0)
    p = rng.uniform(-1, 1, size=(4000, 3))
    n = value_noise(p, 0.2, 3, seed=5)
    assert n.min() >= 0 and n.max() <= 1 and 0.35 < n.mean() < 0.65 and n.std() > 0.05
    assert np.array_equal(n, value_noise(p, 0.2, 3, seed=5)) and not np.array_equal(n, value_noise(p, 0.2, 3, seed=6))
    near = value_noise(p + 1e-4, 0.2, 3, seed=5)  # smooth: a tiny move changes it a little
    assert np.abs(near - n).max() < 0.02


# -- image files ----------------------------------------------------------------------------------

def test_16_bit_images_keep_their_precision_and_channels_are_picked(tmp_path):
    grey16 = np.array([[0, 1, 2, 65535]], dtype=np.uint16)
    cv2.imwrite(str(tmp_path / "g16.png"), grey16)
    v = channel_values(read_image(tmp_path / "g16.png", "k"), "luminance", False, 1.0, "k", tmp_path / "g16.png")
    assert v.tolist() == [[0.0, 1 / 65535, 2 / 65535, 1.0]]  # one 16-bit step apart, not rounded to 8 bits
    inv = channel_values(read_image(tmp_path / "g16.png", "k"), "luminance", True, 2.0, "k", tmp_path / "g16.png")
    assert inv[0, 3] == 0.0 and inv[0, 0] == 1.0
    rgba = np.zeros((1, 1, 4), np.uint8)
    rgba[0, 0] = (10, 20, 30, 40)  # OpenCV order: b, g, r, a
    cv2.imwrite(str(tmp_path / "c.png"), rgba)
    raw = read_image(tmp_path / "c.png", "k")
    got = {c: channel_values(raw, c, False, 1.0, "k", tmp_path)[0, 0] * 255 for c in ("r", "g", "b", "a", "luminance")}
    assert got["r"] == pytest.approx(30) and got["g"] == pytest.approx(20) and got["b"] == pytest.approx(10)
    assert got["a"] == pytest.approx(40) and got["luminance"] == pytest.approx(0.2126 * 30 + 0.7152 * 20 + 0.0722 * 10)


def _png_header(width, height) -> bytes:
    import struct
    import zlib

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + b"IHDR" + ihdr + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))


def test_bad_images_are_refused_in_one_line(tmp_path):
    cv2.imwrite(str(tmp_path / "ok.png"), np.zeros((8, 8), np.uint8))
    cv2.imwrite(str(tmp_path / "rgb.png"), np.zeros((8, 8, 3), np.uint8))
    data = (tmp_path / "ok.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(data[: len(data) // 2])
    (tmp_path / "junk.png").write_bytes(b"not an image at all")
    (tmp_path / "huge.png").write_bytes(_png_header(MAX_SIDE + 1, 4))
    cases = [
        (lambda: read_image(tmp_path / "nope.png", "w"), r"^w: no such image file .*nope.png$"),
        (lambda: read_image(tmp_path, "w"), r"^w: .* is a folder \(expected an image file\)$"),
        (lambda: read_image(tmp_path / "cut.png", "w"), r"^w: cannot read .*cut.png as an image \(not an image, or "
                                                        r"truncated or corrupt\)$"),
        (lambda: read_image(tmp_path / "junk.png", "w"), r"cannot read .*junk.png as an image"),
        (lambda: read_image(tmp_path / "huge.png", "w"), rf"huge.png is {MAX_SIDE + 1}x4 pixels \(at most {MAX_SIDE}"),
        (lambda: channel_values(read_image(tmp_path / "ok.png", "w"), "r", False, 1.0, "w", tmp_path / "ok.png"),
         r'^w: channel = "r": .*ok.png is greyscale \(use "luminance"\)$'),
        (lambda: channel_values(read_image(tmp_path / "rgb.png", "w"), "a", False, 1.0, "w", tmp_path / "rgb.png"),
         r'^w: channel = "a": .*rgb.png has no alpha channel$'),
        (lambda: read_volume("ct/*.png", tmp_path, "luminance", False, 1.0, "w"), r'^w = "ct/\*.png": no slice images'),
    ]
    for call, pattern in cases:
        with pytest.raises(UserError, match=pattern) as err:
            call()
        assert "\n" not in str(err.value)
    (tmp_path / "ct").mkdir()
    cv2.imwrite(str(tmp_path / "ct" / "s2.png"), np.zeros((8, 8), np.uint8))
    cv2.imwrite(str(tmp_path / "ct" / "s10.png"), np.zeros((8, 9), np.uint8))
    with pytest.raises(UserError, match=r"slice s10.png is 9x8 pixels, but s2.png is 8x8 \(slices must be of one size\)"):
        read_volume("ct", tmp_path, "luminance", False, 1.0, "w")


def test_slices_stack_in_natural_order(tmp_path):
    (tmp_path / "ct").mkdir()
    for k in (1, 2, 10):
        cv2.imwrite(str(tmp_path / "ct" / f"s{k}.png"), np.full((4, 4), 10 * k, np.uint8))
    stack = read_volume("ct/s*.png", tmp_path, "luminance", False, 1.0, "w")
    assert stack.shape == (3, 4, 4) and np.allclose(stack[:, 0, 0] * 255, [10, 20, 100])


# -- the random graph and the slab of Fig. 4 -------------------------------------------------------

def _strengths(scene, random_graph, seed, impurity=True):
    from fissure.app.build.inputs import build_inputs
    from fissure.app.scene.load import load_scene
    from fissure.sim.model.graph import EdgeGraph
    from fissure.sim.model.strength import edge_strengths

    spec = load_scene(scene).with_overrides(seed=seed)
    inputs = build_inputs(spec)
    if not impurity:
        inputs.mesh.impurity = []
    graph = EdgeGraph.from_tets(inputs.mesh.T, inputs.mesh.n_vertices)
    mids = 0.5 * (inputs.mesh.X[graph.edges[:, 0]] + inputs.mesh.X[graph.edges[:, 1]])
    return edge_strengths(inputs.mesh, graph, inputs.materials, spec.seed, random_graph), mids


def test_random_graph_is_seeded_and_weakens_a_share_of_the_edges_not_all_alike():
    a, mids = _strengths("slab_impurities", True, 0)
    b, _ = _strengths("slab_impurities", True, 0)
    c, _ = _strengths("slab_impurities", True, 1)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    mean_field, _ = _strengths("slab_impurities", False, 0)
    plain, _ = _strengths("slab_impurities", True, 0, impurity=False)  # the Weibull factors alone
    band = np.abs(mids[:, 0]) < 0.03
    # with the random graph an edge in the band is either weak (x 0.2) or not weakened at all ...
    ratio = a / plain
    assert np.all(np.isclose(ratio, 0.2) | np.isclose(ratio, 1.0))
    weak = np.isclose(ratio[band], 0.2).mean()
    assert 0.2 < weak < 0.9
    # ... without it every edge is weakened by its mean, 1 - 0.8 v, in between
    mean_ratio = mean_field / plain
    assert np.mean(~np.isclose(mean_ratio[band], 0.2) & ~np.isclose(mean_ratio[band], 1.0)) > 0.6
    # the same mean effect: the share of weak edges is the band's mean value
    assert 1 - 0.8 * weak == pytest.approx(np.mean(mean_ratio[band]), abs=0.08)


def _tear(random_graph, frames=8):
    """The quick slab_impurities scene, torn for `frames` frames; (share of crack-face area whose
    rest position lies in the band |x| < 0.1 m, the crack area at rest, the two largest pieces)."""
    from fissure.app.build.inputs import build_inputs
    from fissure.app.scene.load import load_scene
    from fissure.sim.world import World

    spec = load_scene("slab_impurities").with_overrides()
    inputs = build_inputs(spec)
    w = World(inputs.mesh, inputs.materials, inputs.constraints, inputs.solver,
              dataclasses.replace(inputs.fracture, random_graph=random_graph), seed=spec.seed,
              initial_velocity=inputs.initial_velocity)
    try:
        for _ in range((frames - 1) * spec.substeps_per_frame):
            w.step()
        state = w.frame_state()
    finally:
        w.close()
    tri = state.rest[state.triangles[state.crack]]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    inside = np.abs(tri.mean(axis=1)[:, 0]) < 0.1
    return area[inside].sum() / area.sum(), area.sum(), np.sort(np.bincount(state.tet_fragment))[::-1][:2]


def test_the_slab_of_fig_4_tears_at_its_band_with_the_random_graph_and_not_without():
    share, area, big = _tear(random_graph=True)
    assert share > 0.8 and big.min() > 1500, (share, area, big)  # in two halves, at the band
    share_off, area_off, _ = _tear(random_graph=False)
    # and it cracks far more, elsewhere (crumbs stay on their pieces, so count crack area, not
    # fragments: 0.59 m^2 with the random graph, 1.47 without)
    assert share_off < 0.5 and area_off > 2 * area, (share_off, area_off, area)


BOX_SCENE = """
[materials.m]
E = 1e6
nu = 0.3
density = 1e3
strength = 1e6
weibull_shape = 8
fibre_stiffness = FIBRE

[[objects]]
material = "m"
size = [0.8, 0.1, 0.4]
center = [0.0, 0.5, 0.0]
cell_size = 0.05
LAYER

[fracture]
random_graph = false
"""


def _edge_ratios(tmp_path, layer, fibre="0"):
    """Edge strengths with the layer over those without, and the edges' rest midpoints."""
    from fissure.app.build.inputs import build_inputs
    from fissure.app.scene.load import load_scene
    from fissure.sim.model.graph import EdgeGraph
    from fissure.sim.model.strength import edge_strengths

    (tmp_path / "box.toml").write_text(BOX_SCENE.replace("LAYER", layer).replace("FIBRE", fibre))
    spec = load_scene(str(tmp_path / "box.toml"))
    inputs = build_inputs(spec)
    graph = EdgeGraph.from_tets(inputs.mesh.T, inputs.mesh.n_vertices)
    mids = 0.5 * (inputs.mesh.X[graph.edges[:, 0]] + inputs.mesh.X[graph.edges[:, 1]])
    with_layer = edge_strengths(inputs.mesh, graph, inputs.materials, spec.seed, random_graph=False)
    bindings, inputs.mesh.impurity = inputs.mesh.impurity, []
    plain = edge_strengths(inputs.mesh, graph, inputs.materials, spec.seed, random_graph=False)
    inputs.mesh.impurity = bindings
    return with_layer / plain, mids - [0.0, 0.5, 0.0], inputs


def test_a_checkerboard_image_on_a_box_gives_its_edges_the_checker_factors(tmp_path):
    cells = checkerboard(4, 8)  # 8 columns over x (0.1 m each), 4 rows over z (0.1 m each)
    cv2.imwrite(str(tmp_path / "board.png"), np.kron(cells, np.ones((16, 16))).astype(np.uint8) * 255)
    ratio, mid, _ = _edge_ratios(tmp_path, '[[objects.impurity]]\nimage = "board.png"\nstrength_scale = 0.5')
    col = np.floor((mid[:, 0] + 0.4) / 0.1).astype(int)
    row = np.floor((mid[:, 2] + 0.2) / 0.1).astype(int)
    # away from cell borders (1.5 px = 0.0094 m), the factor is 1 - 0.5 v with v the cell's 0 / 1
    clear = (np.abs((mid[:, 0] + 0.4) / 0.1 - np.round((mid[:, 0] + 0.4) / 0.1)) > 0.1) & \
            (np.abs((mid[:, 2] + 0.2) / 0.1 - np.round((mid[:, 2] + 0.2) / 0.1)) > 0.1)
    expected = 1.0 - 0.5 * cells[np.clip(row, 0, 3), np.clip(col, 0, 7)]
    assert clear.sum() > 200
    assert np.allclose(ratio[clear], expected[clear])


def test_a_ramp_wrapped_around_an_axis_gives_the_angle(tmp_path):
    ramp = np.tile(np.linspace(0, 65535, 720), (4, 1)).astype(np.uint16)  # 16-bit: the angle to 1/65535
    cv2.imwrite(str(tmp_path / "ramp.png"), ramp)
    ratio, mid, _ = _edge_ratios(tmp_path, '[[objects.impurity]]\nimage = "ramp.png"\nprojection = "cylindrical"\n'
                                           'axis = "y"\nstrength_scale = 0.5')
    from fissure.sim.model.impurity import cylindrical_uv

    u, _ = cylindrical_uv(mid + [0.0, 0.5, 0.0], "y", (-0.4, 0.45, -0.2), (0.4, 0.55, 0.2))
    away = (u > 0.01) & (u < 0.99)  # not at the seam, where the ramp jumps from 1 to 0
    assert np.allclose(ratio[away], 1.0 - 0.5 * u[away], atol=1e-4)


def test_fibres_painted_in_an_image_point_where_the_colours_say(tmp_path):
    grain = np.zeros((8, 16, 3), np.uint8)
    grain[:, :8] = (128, 128, 255)  # BGR: red 1 -> +x on the left half ...
    grain[:, 8:] = (255, 128, 128)  # ... blue 1 -> +z on the right half
    cv2.imwrite(str(tmp_path / "grain.png"), grain)
    _, _, inputs = _edge_ratios(tmp_path, 'fibre = { field = "image", image = "grain.png" }', fibre="2")
    a, c = inputs.mesh.tet_fibre, inputs.mesh.centroids()
    left, right = c[:, 0] < -0.1, c[:, 0] > 0.1
    assert np.allclose(np.abs(a[left] @ [1.0, 0.0, 0.0]), 1.0, atol=1e-3)
    assert np.allclose(np.abs(a[right] @ [0.0, 0.0, 1.0]), 1.0, atol=1e-3)


def test_a_slice_stack_grades_the_strength_through_the_body_and_stiffness_follows_its_layer(tmp_path):
    (tmp_path / "ct").mkdir()
    for k in range(5):  # slice k (along +z) is uniformly k / 4: a ramp through the thickness
        cv2.imwrite(str(tmp_path / "ct" / f"slice_{k}.png"), np.full((8, 8), round(255 * k / 4), np.uint8))
    ratio, mid, inputs = _edge_ratios(tmp_path, '[[objects.impurity]]\nslices = "ct"\nprojection = "volume"\n'
                                                'axis = "z"\nstrength_scale = 0.5\nstiffness_scale = 0.25')
    depth = (mid[:, 2] + 0.2) / 0.4  # 0 at the first slice, 1 at the last
    assert np.allclose(ratio, 1.0 - 0.5 * depth, atol=2e-3)  # 8-bit slices: 1/255 steps
    from fissure.sim.model.impurity import tet_stiffness

    stiff = tet_stiffness(inputs.mesh.n_tets, inputs.mesh.centroids(), inputs.mesh.impurity)
    z = (inputs.mesh.centroids()[:, 2] + 0.2) / 0.4
    assert np.allclose(stiff, 1.0 - 0.75 * z, atol=3e-3)


HEADER_CASES = {  # name: (pixels, imwrite flags)
    "grey.png": (np.uint8, (37, 53), []), "grey16.png": (np.uint16, (37, 53), []),
    "rgb.png": (np.uint8, (37, 53, 3), []), "rgba16.png": (np.uint16, (37, 53, 4), []),
    "grey.jpg": (np.uint8, (37, 53), []), "colour.jpg": (np.uint8, (37, 53, 3), []),
    "colour.bmp": (np.uint8, (37, 53, 3), []), "alpha.bmp": (np.uint8, (37, 53, 4), []),
    "lossy.webp": (np.uint8, (37, 53, 3), [cv2.IMWRITE_WEBP_QUALITY, 80]),
    "lossless.webp": (np.uint8, (37, 53, 4), [cv2.IMWRITE_WEBP_QUALITY, 101]),
    "grey.tif": (np.uint8, (37, 53), []), "rgb16.tif": (np.uint16, (37, 53, 3), []),
    "float.tif": (np.float32, (37, 53, 3), []),
}


@pytest.mark.parametrize("name", HEADER_CASES)
def test_an_images_header_gives_its_size_and_at_least_its_decoded_bytes(tmp_path, name):
    """The memory estimate reads images' sizes from their headers, before decoding them: exact width
    and height, and no fewer bytes than OpenCV's decoded pixels take."""
    from fissure.app.build.image_header import image_header

    dtype, shape, flags = HEADER_CASES[name]
    rng = np.random.default_rng(1)
    pixels = (rng.random(shape) * (np.iinfo(dtype).max if dtype != np.float32 else 1)).astype(dtype)
    assert cv2.imwrite(str(tmp_path / name), pixels, flags)
    decoded = cv2.imread(str(tmp_path / name), cv2.IMREAD_UNCHANGED)
    header = image_header(tmp_path / name)
    assert (header.width, header.height) == (decoded.shape[1], decoded.shape[0])
    assert decoded.nbytes <= header.decoded_bytes <= 4 / 3 * decoded.nbytes  # (webp: BGR counted as BGRA)
    (tmp_path / "cut.png").write_bytes((tmp_path / name).read_bytes()[:10])
    assert image_header(tmp_path / "cut.png") is None and image_header(tmp_path / "nosuch.png") is None


def _channel_values_widening_everything(image, channel, invert, gamma):
    """How channel_values made its numbers when it widened the whole image to float64 first."""
    v = image.astype(np.float64) / (255.0 if image.dtype == np.uint8 else 65535.0)
    if v.ndim == 2:
        out = v
    elif channel == "luminance":
        out = v[..., :3][..., ::-1] @ np.array([0.2126, 0.7152, 0.0722])
    else:
        out = v[..., {"b": 0, "g": 1, "r": 2, "a": 3}[channel]]
    if invert:
        out = 1.0 - out
    return out ** gamma if gamma != 1.0 else out


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_channel_values_are_the_numbers_of_widening_the_whole_image_bit_for_bit(dtype, tmp_path):
    """channel_values picks the channel before widening and widens colour a block of rows at a time
    (the peak is one float64 plane, not four): the values, and so the goldens, keep every bit."""
    from fissure.app.build.images import ROWS_AT_ONCE, direction_pixels

    rng = np.random.default_rng(2)
    image = rng.integers(0, np.iinfo(dtype).max, (2 * ROWS_AT_ONCE + 3, 41, 4), dtype=dtype)
    for channel, invert, gamma in (("luminance", False, 1.0), ("luminance", True, 2.2), ("r", True, 0.5),
                                   ("a", False, 2.0), ("g", False, 1.0)):
        got = channel_values(image, channel, invert, gamma, "what", tmp_path)
        assert got.dtype == np.float64 and got.flags.c_contiguous
        assert got.tobytes() == _channel_values_widening_everything(image, channel, invert, gamma).tobytes()
    grey = image[..., 0]
    assert channel_values(grey, "luminance", True, 3.0, "w", tmp_path).tobytes() == \
        _channel_values_widening_everything(grey, "luminance", True, 3.0).tobytes()
    wide = image.astype(np.float64) / np.iinfo(dtype).max
    assert direction_pixels(image, "w", tmp_path).tobytes() == (2.0 * wide[..., 2::-1][..., :3] - 1.0).tobytes()
