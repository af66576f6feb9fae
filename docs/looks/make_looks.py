"""The sample renders of docs/looks/: each look on a cube cut in two, one half at rest, the other
lifted off and turned so both crack faces show the inside of the material (rest positions are
kept, as a simulation's fragments keep theirs). The steak's fat is the impurity image
steak_fat.png projected as a scene's impurity layer would be (app.run.render_settings.layer_field).
The wood has splinters in front of it; the metals are also drawn as a bar bent at its middle
(KIND_bar.png), and gold as three such bars of different roughness (gold_roughness.png).

    .venv/bin/python docs/looks/make_looks.py [kind ...]
"""
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

KINDS = ("plain", "wood", "steak", "gold", "alloy", "porcelain", "bread")
HALF = 0.15  # the cube is [-0.15, 0.15]^3 at rest (30 cm: a loaf, a big steak, a block of wood)
CUT = 0.025  # cut across x at x = CUT
RES = (480, 360)


def fat_image(path: Path) -> None:
    """A marbling map: white where there is fat (a cap along one edge, veins through the meat)."""
    from fissure.sim.model.impurity import value_noise

    h = w = 128
    v, u = np.mgrid[0:h, 0:w] / (h - 1.0)
    pts = np.stack([u * 3, v * 3, np.zeros_like(u)], -1).reshape(-1, 3)
    warp = value_noise(pts, 1.0, 3, 7).reshape(h, w)
    veins = np.abs(np.sin(5.0 * (u + 0.9 * warp) + 3.0 * v)) < 0.07 + 0.06 * warp
    specks = value_noise(pts * 3, 1.0, 3, 11).reshape(h, w) > 0.68
    cap = v > 0.84 + 0.04 * np.sin(7 * u)
    image = ((veins | specks | cap) * 255).astype(np.uint8)
    import cv2

    cv2.imwrite(str(path), image)


def cut_cube():
    """Two pieces of one cube cut at x = CUT: the left at rest, the right moved and turned."""
    from fissure.render.fragfile import FragmentFrame
    from fissure.render.primitives import box

    left = box((-HALF, -HALF, -HALF), (CUT, HALF, HALF), fragment=0)
    right = box((CUT, -HALF, -HALF), (HALF, HALF, HALF), fragment=1)
    crack = []
    for piece, x in ((left, CUT), (right, CUT)):
        face_x = piece.rest[piece.faces][:, :, 0]
        crack.append(np.all(np.isclose(face_x, x), axis=1).astype(np.uint8))
    angle = math.radians(55.0)
    c, s = math.cos(angle), math.sin(angle)
    turn = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    pivot = np.array([CUT, -HALF, 0.0])
    moved = (right.rest - pivot) @ turn.T + pivot + np.array([0.15, 0.0, 0.11])
    n = len(left.rest)
    return FragmentFrame(
        positions=np.concatenate([left.rest, moved]), rest=np.concatenate([left.rest, right.rest]),
        fragment=np.concatenate([left.fragment, right.fragment]),
        faces=np.concatenate([left.faces, right.faces + n]), face_crack=np.concatenate(crack))


def splinters(count: int = 5, seed: int = 3):
    """Thin pieces torn along the grain (z) out of the cube's rest volume, lying on the ground in
    front of it: every face a crack face, each piece a few centimetres long."""
    from fissure.render.fragfile import FragmentFrame
    from fissure.render.primitives import box, merge

    rng = np.random.default_rng(seed)
    pieces = []
    for i in range(count):
        size = np.array([0.006, 0.004, 0.03]) * rng.uniform(0.7, 1.3, 3)
        lo = rng.uniform((-HALF, 0.0, -HALF), (HALF - size[0], 2 * HALF - size[1], HALF - size[2]))
        piece = box(lo, lo + size, fragment=2 + i, crack=1)
        angle = rng.uniform(0, np.pi)
        c, s_ = np.cos(angle), np.sin(angle)
        turn = np.array([[c, 0, s_], [0, 1, 0], [-s_, 0, c]])
        centre = lo + size / 2
        spot = np.array([rng.uniform(-0.05, 0.25), size[1] / 2, rng.uniform(0.17, 0.26)])
        positions = (piece.rest - centre) @ turn.T + spot
        pieces.append(FragmentFrame(positions=positions, rest=piece.rest, fragment=piece.fragment, faces=piece.faces,
                                    face_crack=piece.face_crack))
    return merge(*pieces)


BAR = (0.30, 0.032, 0.028)  # the metals' bar: length along x, height, depth (gold_pure's ingot)
BEND_DEG = 70.0  # the bar's bend, over its middle BEND_SPAN of its length
BEND_SPAN = 0.5
METALS = ("gold", "alloy")  # drawn on the bent bar too: its highlights and reflections follow the bend


def bent_bar(n: int = 96):
    """gold_pure's bar after the punch: straight at rest, bent at its middle (the ends up), each
    of its four sides its own vertices so that normals are smooth along the bend and the edges
    stay sharp; the ends closed by flat caps."""
    length, height, depth = BAR
    half_arc = BEND_SPAN * length / 2
    radius = half_arc / math.radians(BEND_DEG / 2)
    x = np.linspace(-length / 2, length / 2, n + 1)
    corners = [(0.0, -depth / 2), (height, -depth / 2), (height, depth / 2), (0.0, depth / 2)]  # (y, z), round x
    rest, faces, start = [], [], 0
    for side in range(4):
        (y0, z0), (y1, z1) = corners[side], corners[(side + 1) % 4]
        for y, z in ((y0, z0), (y1, z1)):
            rest.append(np.stack([x, np.full_like(x, y), np.full_like(x, z)], -1))
        i = start + np.arange(n)
        j = i + n + 1
        faces += [np.stack([i, i + 1, j + 1], -1), np.stack([i, j + 1, j], -1)]
        start += 2 * (n + 1)
    for end, flip in ((0, False), (n, True)):
        cap = [start + k for k in range(4)]
        rest.append(np.array([[x[end], y, z] for y, z in corners]))
        tris = [(cap[0], cap[1], cap[2]), (cap[0], cap[2], cap[3])]
        faces.append(np.array([t[::-1] for t in tris] if flip else tris))
        start += 4
    rest = np.concatenate(rest)
    faces = np.concatenate(faces)
    # orient outward: the sides as built turn one way; flip all if the first side's normal points in
    a, b, c = rest[faces[0]]
    if np.cross(b - a, c - a)[2] > 0:
        faces = faces[:, ::-1]
    theta = np.clip(rest[:, 0], -half_arc, half_arc) / radius
    beyond = rest[:, 0] - np.clip(rest[:, 0], -half_arc, half_arc)
    out = radius - (rest[:, 1] - height / 2)  # the neutral axis at mid-height; the centre of the bend above
    positions = np.stack([out * np.sin(theta) + beyond * np.cos(theta), radius - out * np.cos(theta)
                          + beyond * np.sin(theta), rest[:, 2]], -1)
    positions[:, 1] -= positions[:, 1].min()
    from fissure.render.fragfile import FragmentFrame

    return FragmentFrame(positions=positions, rest=rest, fragment=np.zeros(len(rest)), faces=faces)


def style_of(look):
    from fissure.render.style import Style

    return Style(surface_color=(0.62, 0.60, 0.56), interior_color=(0.80, 0.42, 0.20), looks=(look,),
                 background_top=(0.62, 0.70, 0.80), background_bottom=(0.92, 0.93, 0.95),
                 ground_color=(0.55, 0.55, 0.52))


def bar_set_up():
    """Camera and light of the bent bar: in front of it and above; the light behind it, so that its
    top face carries the key's highlight where the bend turns that face to it."""
    from fissure.render.camera import Camera, Light

    return (Camera(position=(0.1, 0.22, 0.3), target=(0.0, 0.04, 0.0), fov_deg=40.0),
            Light(direction=(-0.25, 1.0, -0.55)))


ROUGHNESS = (0.1, 0.3, 0.6)  # gold_roughness.png: the same bar at these, back to front


def roughness_bars():
    """Three bent bars one behind the other, material i drawn with ROUGHNESS[i]."""
    from fissure.render.fragfile import FragmentFrame
    from fissure.render.primitives import merge

    bars = []
    for i in range(len(ROUGHNESS)):
        bar = bent_bar()
        shift = np.array([0.0, 0.0, 0.09 * (i - 1)])
        bars.append(FragmentFrame(positions=bar.positions + shift, rest=bar.rest, fragment=np.full(len(bar.rest), i),
                                  faces=bar.faces, face_material=np.full(len(bar.faces), i)))
    return merge(*bars)


def main(kinds) -> int:
    from fissure.app.runtime import init_taichi

    init_taichi("cpu", None, "f32")
    from fissure.app.run.render_settings import layer_field
    from fissure.render.camera import Camera, Light
    from fissure.render.imageio import write_png
    from fissure.render.looks import Look
    from fissure.render.renderer import render_frame

    fat = HERE / "steak_fat.png"
    if not fat.exists():
        fat_image(fat)
    frame = cut_cube()
    frame.positions[:, 1] += HALF  # standing on the ground
    frame.rest[:, 1] += HALF
    lo, hi = (-HALF, 0.0, -HALF), (HALF, 2 * HALF, HALF)
    camera = Camera(position=(0.375, 0.5, 0.85), target=(0.1, 0.125, 0.0), fov_deg=40.0)
    light = Light(direction=(-0.5, 1.0, 0.6))
    # the wood's and the steak's fibres run along z, in the plane of the cut: its faces split along the grain
    params = {"wood": {"axis": (0.0, 0.0, 1.0), "origin": (-0.22, 0.05, 0.0)}, "steak": {"axis": (0.0, 0.0, 1.0)},
              "bread": {"bounds_min": lo, "bounds_max": hi}}
    for kind in kinds:
        style = style_of(Look(kind, params.get(kind, {})))
        shown = frame
        if kind == "wood":
            from fissure.render.primitives import merge

            shown = merge(frame, splinters())
        fields = None
        if kind == "steak":
            fields = {0: layer_field({"image": str(fat), "channel": "luminance", "invert": False, "gamma": 1.0,
                                      "projection": {"kind": "planar", "axis": "x", "lo": lo, "hi": hi}})}
        write_png(HERE / f"{kind}.png", render_frame(shown, camera, light, style, RES, fields=fields))
        print(f"wrote {HERE / f'{kind}.png'}")
        if kind in METALS:
            write_png(HERE / f"{kind}_bar.png", render_frame(bent_bar(), *bar_set_up(), style, RES))
            print(f"wrote {HERE / f'{kind}_bar.png'}")
    if "gold" in kinds:
        style = replace(style_of(Look("gold")), looks=tuple(Look("gold", {"roughness": r, "tint": 0.0}) for r in ROUGHNESS))
        light = bar_set_up()[1]
        camera = Camera(position=(0.14, 0.3, 0.46), target=(0.0, 0.03, 0.0), fov_deg=40.0)
        write_png(HERE / "gold_roughness.png", render_frame(roughness_bars(), camera, light, style, RES))
        print(f"wrote {HERE / 'gold_roughness.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:] or KINDS))
