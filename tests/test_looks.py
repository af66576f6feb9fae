"""Looks (solid textures of the rest position): wood rings, rest positions rather than current
ones, steak fat exactly where the impurity image is white, gold's tinted highlight, determinism,
plain unchanged; the scene keys and render.json's record of them."""
import colorsys
import json
from dataclasses import replace

import cv2
import numpy as np
import pytest

from fissure.render.camera import Camera, Light, camera_view
from fissure.render.looks import KINDS, Look
from fissure.render.primitives import box, quad, sphere
from fissure.render.renderer import render_frame
from fissure.render.style import Style

BLACK = (0.0, 0.0, 0.0)
FLAT = Style(ground=False, background_top=BLACK, background_bottom=BLACK, supersample=1, shadow_map=256)
CLOSE = Camera(position=(0.0, 0.0, 1.6), target=(0.0, 0.0, 0.0))
HEADLIGHT = Light(direction=(0.0, 0.0, 1.0), intensity=0.7, ambient=0.3, fill=0.0)


def looking(kind, **params):
    return replace(FLAT, looks=(Look(kind, params),))


def face_on(half=0.5):
    """A square at z = 0 facing the camera, rest = current."""
    return quad((0, 0, 0), (half, 0, 0), (0, half, 0))


def rest_under_pixels(camera, res, z=0.0):
    """f64[H, W, 3]: where each pixel centre's ray meets the plane z (numpy twin of the shader's ray)."""
    view = camera_view(camera, *res)
    y, x = np.mgrid[0:res[1], 0:res[0]] + 0.5
    ray = (view.forward + ((x - view.cx) / view.scale)[..., None] * view.right
           - ((y - view.cy) / view.scale)[..., None] * view.up)
    t = (z - view.origin[2]) / ray[..., 2]
    return view.origin + t[..., None] * ray


def test_wood_shows_rings_about_its_axis_at_the_ring_spacing():
    spacing, res = 0.1, (128, 96)
    style = looking("wood", axis=(0, 0, 1), origin=(0, 0, 0), ring_spacing=spacing, ring_noise=0.0, grain=0.0,
                    heart_radius=0.01, tint=0.0)
    image = render_frame(face_on(), CLOSE, HEADLIGHT, style, res)
    row = image[res[1] // 2, :, :].astype(float).mean(axis=1)  # through the axis
    inside = row > 0
    line = row[inside]
    dark = line < 0.5 * (line.min() + line.max())
    starts = int(np.count_nonzero(dark[1:] & ~dark[:-1]))  # early wood -> latewood: one per ring
    expected = 2 * 0.5 / spacing  # the square spans 0.5 m on each side of the axis
    assert abs(starts - expected) <= 1, (starts, expected)
    # rings are circles: the column through the axis crosses as many
    col = image[:, res[0] // 2, :].astype(float).mean(axis=1)
    col = col[col > 0]
    dark_col = col < 0.5 * (col.min() + col.max())
    assert abs(int(np.count_nonzero(dark_col[1:] & ~dark_col[:-1])) - starts) <= 1


def test_the_colour_follows_the_rest_position_not_the_current_one():
    """A piece moved away from where it was cut shows the material of where it came from."""
    res, shift = (96, 72), np.array([0.25, 0.125, 0.0])
    moved = face_on()
    moved.rest = moved.positions + shift.astype(np.float32)  # it was cut out of the log over there
    at_rest = face_on()
    wood = dict(axis=(0, 0, 1), ring_spacing=0.07, tint=0.0)
    shown = render_frame(moved, CLOSE, HEADLIGHT, looking("wood", origin=(0, 0, 0), **wood), res).astype(int)
    # the same material seen at rest with the log's axis moved by -shift: the same rest offsets
    same = render_frame(at_rest, CLOSE, HEADLIGHT, looking("wood", origin=tuple(-shift), **wood), res).astype(int)
    current = render_frame(at_rest, CLOSE, HEADLIGHT, looking("wood", origin=(0, 0, 0), **wood), res).astype(int)
    covered = shown.max(axis=2) > 0
    assert np.abs(shown - same)[covered].mean() < 1.0
    assert np.abs(shown - current)[covered].mean() > 10.0


def test_a_crack_face_shows_the_interior_where_it_was_cut():
    """Two crack faces at the same current place, cut from different depths of a log: one from
    near the axis (heartwood), one from far out: they differ, as their rest positions do."""
    res = (64, 48)
    style = looking("wood", axis=(0, 0, 1), origin=(0, 0, 0), ring_contrast=0.0, grain=0.0, heart_radius=0.1,
                    tint=0.0)
    near, far = face_on(0.05), face_on(0.05)
    near.face_crack[:] = 1
    far.face_crack[:] = 1
    far.rest = far.positions + np.float32([0.4, 0.0, 0.0])
    a = render_frame(near, CLOSE, HEADLIGHT, style, res).astype(int)
    b = render_frame(far, CLOSE, HEADLIGHT, style, res).astype(int)
    centre = (res[1] // 2, res[0] // 2)
    assert a[centre].sum() < b[centre].sum() - 20  # darker heartwood near the axis


@pytest.fixture()
def fat_image(tmp_path):
    """A 64x64 impurity image: white (fat) in a disc and a stripe, black elsewhere."""
    v, u = np.mgrid[0:64, 0:64] / 63.0
    white = ((u - 0.35) ** 2 + (v - 0.4) ** 2 < 0.2 ** 2) | (np.abs(v - 0.8) < 0.06)
    path = tmp_path / "fat.png"
    cv2.imwrite(str(path), (white * 255).astype(np.uint8))
    return path


def test_steak_fat_is_exactly_where_the_impurity_image_is_white(fat_image):
    from fissure.app.run.render_settings import layer_field

    res = (96, 72)
    record = {"image": str(fat_image), "channel": "luminance", "invert": False, "gamma": 1.0,
              "projection": {"kind": "planar", "axis": "z", "lo": [-0.5, -0.5, -0.5], "hi": [0.5, 0.5, 0.5]}}
    field = layer_field(record)
    style = looking("steak", streak=0.0, tint=0.0, fat_softness=0.0, specular=0.0)  # no wet sheen
    image = render_frame(face_on(), CLOSE, HEADLIGHT, style, res, fields={0: field}).astype(float)
    # the image's projection under every pixel centre, evaluated by the physics' own sampler
    rest = rest_under_pixels(CLOSE, res)
    covered = image.max(axis=2) > 0
    value = np.zeros(res[::-1])
    value[covered] = field(rest[covered])
    red, green = image[..., 0], image[..., 1]
    fat_pixel = green > 0.5 * red  # fat is near white; muscle is deep red
    decided = covered & (np.abs(value - 0.5) > 0.25)  # off the bilinear edge of the image's pixels
    agree = fat_pixel[decided] == (value[decided] > 0.5)
    assert agree.mean() > 0.995, agree.mean()
    assert 0.1 < fat_pixel[covered].mean() < 0.5  # both are there
    # without the field the same steak has no fat at all
    lean = render_frame(face_on(), CLOSE, HEADLIGHT, style, res).astype(float)
    assert not (lean[..., 1] > 0.5 * lean[..., 0])[covered].any()


def _highlight(image):
    """sRGB of the brightest pixel."""
    flat = image.reshape(-1, 3).astype(float)
    return flat[np.argmax(flat.sum(axis=1))] / 255.0


def test_gold_highlight_is_tinted_by_its_colour_plain_is_white():
    ball = sphere((0, 0, 0), 0.4, 24, 32)
    light = Light(direction=(0.3, 0.5, 1.0), intensity=0.8, ambient=0.1, fill=0.0)
    grey = replace(FLAT, surface_color=(0.5, 0.5, 0.5), specular=0.6, shininess=60.0)
    plain = _highlight(render_frame(ball, CLOSE, light, grey, (96, 72)))
    gold_look = Look("gold")
    gold = _highlight(render_frame(ball, CLOSE, light, replace(grey, looks=(gold_look,)), (96, 72)))
    base_h, base_s, _ = colorsys.rgb_to_hsv(*gold_look.get("color"))
    h, s, _ = colorsys.rgb_to_hsv(*gold)
    assert abs(h - base_h) < 0.04 and s > 0.3, (gold, h, base_h, s)
    assert colorsys.rgb_to_hsv(*plain)[1] < 0.08, plain


def test_every_look_renders_the_same_bytes_twice_and_seeds_change_the_noise():
    frame = box((-0.3, -0.3, -0.3), (0.3, 0.3, 0.3))
    camera = Camera(position=(0.9, 0.8, 1.2), target=(0.0, 0.0, 0.0))
    images = {}
    for kind in KINDS:
        style = replace(Style(supersample=1, shadow_map=256), looks=(Look(kind),))
        first = render_frame(frame, camera, Light(), style, (64, 48))
        assert np.array_equal(first, render_frame(frame, camera, Light(), style, (64, 48))), kind
        images[kind] = first
    for a in KINDS:  # and they are different looks
        for b in KINDS:
            assert a == b or not np.array_equal(images[a], images[b]), (a, b)
    reseeded = replace(Style(supersample=1, shadow_map=256), looks=(Look("wood", {"seed": 5}),))
    assert not np.array_equal(images["wood"], render_frame(frame, camera, Light(), reseeded, (64, 48)))


def test_a_plain_look_is_the_renderer_without_looks():
    frame = box((-0.3, -0.3, -0.3), (0.3, 0.3, 0.3))
    camera = Camera(position=(0.9, 0.8, 1.2), target=(0.0, 0.0, 0.0))
    assert np.array_equal(render_frame(frame, camera, Light(), Style(), (64, 48)),
                          render_frame(frame, camera, Light(), Style(looks=(Look("plain"),)), (64, 48)))


def test_porcelain_cracks_are_matte_and_bread_cracks_are_crumb_inside_a_crust_rim():
    res = (64, 48)
    glazed, body = face_on(0.3), face_on(0.3)
    body.face_crack[:] = 1
    style = looking("porcelain", tint=0.0)
    a = render_frame(glazed, CLOSE, HEADLIGHT, style, res).astype(int)
    b = render_frame(body, CLOSE, HEADLIGHT, style, res).astype(int)
    centre = (res[1] // 2, res[0] // 2)
    assert a[centre].sum() > b[centre].sum() + 30  # the glaze is whiter than the body
    loaf = looking("bread", bounds_min=(-0.3, -0.3, -0.3), bounds_max=(0.3, 0.3, 0.3), crust_depth=0.05, tint=0.0)
    cut = face_on(0.3)
    cut.face_crack[:] = 1
    image = render_frame(cut, CLOSE, HEADLIGHT, loaf, res).astype(float)
    lum = image.mean(axis=2)
    column, row = (int(v) for v in camera_view(CLOSE, *res).project([0.0, 0.3 - 0.012, 0.0])[0][:2])
    rim, middle = lum[row, column], lum[res[1] // 2, res[0] // 2]
    assert rim < 0.8 * middle  # dark crust 12 mm inside the edge of the cut, pale crumb in the middle



def _distinct_looks():
    """One look per kind (plain included), every parameter set to a value no other slot holds."""
    from fissure.render.looks import COLOURS, INTEGERS, VECTORS, keys_of

    looks, n = [], 0
    for kind in KINDS:
        params = {}
        for name in keys_of(kind):
            n += 1
            if name in COLOURS or name in VECTORS:
                params[name] = (n / 300.0, n / 300.0 + 0.1, n / 300.0 + 0.2)
            else:
                params[name] = n if name in INTEGERS else n / 64.0
        looks.append(Look(kind, params))
    return looks


def _expected(look, name):
    value = np.asarray(look.get(name), float)
    if name == "axis":
        value = value / np.linalg.norm(value)
    return value.astype(np.float32)


def test_each_kind_packs_its_own_parameters_at_their_own_offsets():
    from fissure.render.looks import HEADER, HOST_ONLY, LAYOUT, PARAMS, ROW_WIDTH, pack, unpack, width_of

    for kind in KINDS:
        at = LAYOUT[kind]
        own = {name for name, per in PARAMS.items() if kind in per and name not in HOST_ONLY}
        assert set(at) == set(HEADER) | own, kind  # every parameter has an offset, and nothing else does
        assert all(at[name] == LAYOUT["plain"][name] for name in HEADER)
        spans = sorted((at[name], at[name] + width_of(name)) for name in at)
        assert all(end <= start for (_, end), (start, _) in zip(spans, spans[1:])), kind  # no two overlap
        assert spans[0][0] == 0 and spans[-1][1] <= ROW_WIDTH
    looks = _distinct_looks()
    for m, look in enumerate(looks):
        row = pack(looks, m, has_field=True)
        assert row.shape == (ROW_WIDTH,) and row.dtype == np.float32
        at = LAYOUT[look.kind]
        kind, values = unpack(row)
        assert kind == look.kind and set(values) == set(at) - {"kind"}
        assert values["has_field"] == (0.0 if look.plain else 1.0)
        for name in at.keys() - set(HEADER):
            got = row[at[name]:at[name] + width_of(name)]
            assert np.array_equal(got, np.atleast_1d(_expected(look, name))), (kind, name)
            assert np.array_equal(np.float32(values[name]), _expected(look, name)), (kind, name)
    bread = pack((Look("bread"),), 0)  # bounds the caller did not fill in: a unit box
    assert unpack(bread)[1]["bounds_min"] == (-0.5, -0.5, -0.5) and unpack(bread)[1]["bounds_max"] == (0.5, 0.5, 0.5)


def test_the_shader_reads_each_parameter_by_its_name():
    """render.texture.param / param3 read back, in a kernel, exactly what pack wrote."""
    import taichi as ti

    from fissure.render.looks import LAYOUT, pack_all, width_of
    from fissure.render.texture import param, param3

    looks = _distinct_looks()
    rows = pack_all(looks, len(looks))
    reads = [(m, look.kind, name) for m, look in enumerate(looks) for name in LAYOUT[look.kind]]
    starts = np.cumsum([0] + [width_of(name) for _, _, name in reads]).tolist()
    plan = [(starts[i], m, kind, name, width_of(name) == 3) for i, (m, kind, name) in enumerate(reads)]

    def reader(steps):  # one kernel per kind: each unrolls only that kind's reads
        @ti.kernel
        def read(table: ti.types.ndarray(dtype=ti.f32, ndim=2), out: ti.types.ndarray(dtype=ti.f32, ndim=1)):
            for start, m, kind, name, vector in ti.static(steps):
                if ti.static(vector):
                    v = param3(table, m, kind, name)
                    for c in ti.static(range(3)):
                        out[start + c] = v[c]
                else:
                    out[start] = param(table, m, kind, name)
        return read

    out = np.zeros(starts[-1], np.float32)
    for kind in KINDS:
        reader([step for step in plan if step[2] == kind])(rows, out)
    for i, (m, kind, name) in enumerate(reads):
        got = out[starts[i]:starts[i + 1]]
        if name == "kind":
            assert got[0] == KINDS.index(kind)
        elif name == "has_field":
            assert got[0] == 0.0
        else:
            assert np.array_equal(got, np.atleast_1d(_expected(looks[m], name))), (kind, name)


# --- scene keys and render.json ---------------------------------------------------------------

SCENE = """
[materials.m]
E = 1e6
nu = 0.3
density = 1e3
strength = 5e4
{look}

[[objects]]
material = "m"
size = [0.4, 0.1, 0.1]
{layer}
"""
LAYER = """
[[objects.impurity]]
image = "fat.png"
projection = "planar"
axis = "x"
strength_scale = 0.3
"""


def _scene(tmp_path, look, layer="", name="s.toml"):
    path = tmp_path / name
    path.write_text(SCENE.format(look=look, layer=layer))
    return path


def test_look_keys_are_read_with_kind_defaults(tmp_path, fat_image):
    from fissure.app.run.render_settings import material_looks
    from fissure.app.scene.load import load_scene

    spec = load_scene(_scene(fat_image.parent, 'look = { kind = "wood", ring_spacing = 0.02 }'))
    (look,) = material_looks(spec)
    assert look.kind == "wood" and look.get("ring_spacing") == 0.02 and look.get("ring_contrast") == 0.7
    assert look.get("origin") == (0.0, 0.0, 0.0)  # the object's centre
    steak = load_scene(_scene(fat_image.parent, 'look = { kind = "steak" }', LAYER, "steak.toml"))
    assert steak.materials["m"].look.fat_source == (0, 0)
    lean = load_scene(_scene(fat_image.parent, 'look = { kind = "steak" }', "", "lean.toml"))
    assert lean.materials["m"].look.fat_source is None


@pytest.mark.parametrize("look, layer, message", [
    ('look = { kind = "stake" }', "", "materials.m.look.kind = \"stake\": must be one of"),
    ('look = { kind = "steak", ring_spacing = 0.1 }', "", 'materials.m.look.ring_spacing = 0.1: only for kind = "wood"'),
    ('look = { kind = "wood", ring_spacing = 0 }', "", "materials.m.look.ring_spacing = 0: must be > 0"),
    ('look = { kind = "gold", color = [1.2, 0.5, 0.1] }', "", "materials.m.look.color[0] = 1.2: must be"),
    ('look = { kind = "steak", fat_layer = 1 }', LAYER, "materials.m.look.fat_layer = 1: no such impurity layer"),
    ('look = { kind = "steak", fat_layer = 0 }', "", "materials.m.look.fat_layer = 0: no impurity layer"),
    ('look = { kind = "plain", tint = 0.5 }', "", "materials.m.look.tint = 0.5: only for kind ="),
    ('look = { kind = "wood", ringspacing = 0.1 }', "", "did you mean 'ring_spacing'?"),
    ('look = "wood"', "", 'materials.m.look = "wood": expected a table'),
])
def test_bad_look_keys_are_one_line_errors(tmp_path, fat_image, look, layer, message):
    from fissure.app.errors import UserError
    from fissure.app.scene.load import load_scene

    with pytest.raises(UserError) as err:
        load_scene(_scene(fat_image.parent, look, layer, "bad.toml"))
    assert message in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_render_json_carries_the_looks_and_the_fat_and_refuses_a_changed_image(tmp_path, fat_image):
    from fissure.app.build.inputs import build_mesh
    from fissure.app.errors import UserError
    from fissure.app.run import render_settings as look
    from fissure.app.scene.load import load_scene

    spec = load_scene(_scene(fat_image.parent, 'look = { kind = "steak", streak = 0.1 }', LAYER, "steak.toml"))
    mesh, _ = build_mesh(spec)
    camera, light, style, res = look.render_settings(spec, mesh)
    records = look.field_records(spec, mesh)
    run = tmp_path / "run"
    run.mkdir()
    look.save(run, camera, light, style, res, fields=records)
    data = json.loads((run / "render.json").read_text())
    assert data["style"]["looks"][0]["kind"] == "steak" and data["fields"]["0"]["image"] == str(fat_image)
    camera2, light2, style2, res2, records2 = look.load_all(run)
    assert style2 == style and records2 == {"0": records[0]}
    # the fat the re-render draws is the physics' impurity layer, value for value
    points = mesh.X[:50]
    assert np.array_equal(look.fields_of(records2)[0](points), mesh.impurity[0].layer.values(points))
    cv2.imwrite(str(fat_image), np.zeros((8, 8), np.uint8))
    with pytest.raises(UserError, match="has changed since the run"):
        look.fields_of(records2)


def linear(srgb: np.ndarray) -> np.ndarray:
    """Linear RGB of 8-bit sRGB codes: brightness is compared there, where light adds."""
    c = srgb.astype(float) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def saturation(image: np.ndarray) -> np.ndarray:
    """(max - min) / max per pixel: 0 grey, 1 a pure hue."""
    return (image.max(axis=2) - image.min(axis=2)) / np.maximum(image.max(axis=2), 1e-6)


def _fat_and_lean(fat_image, **params):
    """A face-on steak under a dim headlight whose fat is fat_image: (linear image, fat mask, lean
    mask) of the pixels well inside either."""
    from fissure.app.run.render_settings import layer_field

    res = (96, 72)
    record = {"image": str(fat_image), "channel": "luminance", "invert": False, "gamma": 1.0,
              "projection": {"kind": "planar", "axis": "z", "lo": [-0.5, -0.5, -0.5], "hi": [0.5, 0.5, 0.5]}}
    field = layer_field(record)
    style = looking("steak", streak=0.0, tint=0.0, fat_softness=0.0, **params)
    dim = Light(direction=(0.0, 0.0, 1.0), intensity=0.3, ambient=0.1, fill=0.0)  # nothing near white
    image = linear(render_frame(face_on(), CLOSE, dim, style, res, fields={0: field}))
    rest = rest_under_pixels(CLOSE, res)
    covered = image.max(axis=2) > 0
    value = np.zeros(res[::-1])
    value[covered] = field(rest[covered])
    return image, covered & (value > 0.9), covered & (value < 0.1)


def test_steak_fat_is_paler_and_glossier_than_the_lean(fat_image):
    matte, fat, lean = _fat_and_lean(fat_image, specular=0.0, fat_specular=0.0)
    assert fat.sum() > 100 and lean.sum() > 100
    luminance = matte @ np.array([0.2126, 0.7152, 0.0722])
    assert luminance[fat].mean() > 2 * luminance[lean].mean()
    assert saturation(matte)[fat].mean() < 0.5 * saturation(matte)[lean].mean()  # pale: nearer white than red
    # the headlight's highlight (the middle of the square faces it) adds more on the fat
    glossy, _, _ = _fat_and_lean(fat_image)
    gain = (glossy - matte).sum(axis=2)
    assert gain[fat].max() > 1.5 * gain[lean].max(), (gain[fat].max(), gain[lean].max())


def _gradient_along_and_across(axis):
    """Mean |change| of brightness between neighbouring pixels along x and along y of a face-on
    steak crack face whose fibres run along `axis`."""
    crack = face_on()
    crack.face_crack[:] = 1
    style = looking("steak", axis=axis, tint=0.0, specular=0.0)
    image = render_frame(crack, CLOSE, HEADLIGHT, style, (128, 96)).astype(float)[..., 0]
    inner = image[8:-8, 24:-24]
    return np.abs(np.diff(inner, axis=1)).mean(), np.abs(np.diff(inner, axis=0)).mean()


def test_a_steak_crack_face_shows_its_fibres_as_streaks_along_their_direction():
    along_x, across_x = _gradient_along_and_across((1.0, 0.0, 0.0))
    assert across_x > 2 * along_x, (along_x, across_x)  # little change along the fibres, much across
    along_y, across_y = _gradient_along_and_across((0.0, 1.0, 0.0))
    assert along_y > 2 * across_y, (along_y, across_y)  # x is now across them


def test_a_steak_look_without_an_axis_takes_its_uniform_fibre_direction(tmp_path):
    from fissure.app.run.render_settings import material_looks
    from fissure.app.scene.load import load_scene

    fibre = 'fibre = { field = "uniform", direction = [0.0, 0.0, 1.0] }'
    fibrous = 'fibre_stiffness = 2.0\nlook = { kind = "steak"'
    spec = load_scene(_scene(tmp_path, fibrous + " }", fibre))
    assert material_looks(spec)[0].get("axis") == pytest.approx((0.0, 0.0, 1.0))
    spec = load_scene(_scene(tmp_path, fibrous + ", axis = [0, 1, 0] }", fibre))
    assert material_looks(spec)[0].get("axis") == pytest.approx((0.0, 1.0, 0.0))  # given: kept
    assert material_looks(load_scene(_scene(tmp_path, 'look = { kind = "steak" }')))[0].get("axis") == (1.0, 0.0, 0.0)


def test_a_wood_crack_along_the_grain_shows_the_rings_across_it_and_the_grain_along_it():
    """A split through a log's axis: a crack face in a plane that holds the axis (here y, 0.6 m to
    the left of the face) shows each ring as a band along the axis, one band per ring spacing
    along the radius (x), and barely changes along the axis."""
    spacing, res = 0.1, (128, 96)
    split = face_on()
    split.face_crack[:] = 1
    style = looking("wood", axis=(0, 1, 0), origin=(-0.6, 0, 0), ring_spacing=spacing, ring_noise=0.0, grain=0.2,
                    heart_radius=0.01, tint=0.0)
    image = render_frame(split, CLOSE, HEADLIGHT, style, res).astype(float).mean(axis=2)
    inner = image[10:-10, 26:-26]
    across = inner[inner.shape[0] // 2]  # along the radius
    dark = across < 0.5 * (across.min() + across.max())
    bands = int(np.count_nonzero(dark[1:] & ~dark[:-1]))
    rest_x = rest_under_pixels(CLOSE, res)[res[1] // 2, 26:-26, 0]
    expected = np.ptp(rest_x) / spacing
    assert abs(bands - expected) <= 1.5, (bands, expected)
    along_change = np.abs(np.diff(inner, axis=0)).mean()
    across_change = np.abs(np.diff(inner, axis=1)).mean()
    assert across_change > 3 * along_change, (across_change, along_change)


def test_piece_sizes_are_the_rest_diagonals_of_the_fragments():
    from fissure.render.primitives import merge
    from fissure.render.renderer import piece_sizes

    frame = merge(box((0, 0, 0), (1, 2, 2), fragment=0), box((5, 5, 5), (5.01, 5.02, 5.02), fragment=2),
                  box((9, 9, 9), (10, 10, 10), fragment=2))  # a collider drawn after them, its own piece 2
    assert piece_sizes(frame, 24) == pytest.approx([3.0, 0.0, 0.03], abs=1e-6)
    assert piece_sizes(frame)[2] > 5  # counted in when it is not left out


def test_wood_splinters_are_lighter_and_paler_than_the_log():
    """The same piece beside a log 100 times its size (a splinter) and beside one of its own size."""
    from fissure.render.primitives import merge

    piece = face_on(0.3)  # 0.85 m across at rest
    far = (1e3, 0.0, 0.0)  # out of sight, off the light's path

    def beside(half):
        log = quad(far, (half, 0, 0), (0, half, 0), fragment=1)
        return merge(piece, log)

    wood = dict(axis=(0, 0, 1), origin=(0, 0, 0), tint=0.0, specular=0.0)
    log = linear(render_frame(beside(0.3), CLOSE, HEADLIGHT, looking("wood", **wood), (64, 48)))
    splinter = linear(render_frame(beside(30.0), CLOSE, HEADLIGHT, looking("wood", **wood), (64, 48)))
    covered = log.max(axis=2) > 0
    assert splinter[covered].mean() > 1.2 * log[covered].mean()
    assert saturation(splinter)[covered].mean() < 0.85 * saturation(log)[covered].mean()
    same = linear(render_frame(beside(30.0), CLOSE, HEADLIGHT, looking("wood", splinter_lighten=0.0, **wood),
                               (64, 48)))
    assert np.array_equal(same, log)  # splinter_lighten = 0: no splinters
