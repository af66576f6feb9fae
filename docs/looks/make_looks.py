"""The sample renders of docs/looks/: each look on a cube cut in two, one half at rest, the other
lifted off and turned so both crack faces show the inside of the material (rest positions are
kept, as a simulation's fragments keep theirs). The steak's fat is the impurity image
steak_fat.png projected as a scene's impurity layer would be (app.run.render_settings.layer_field).

    PYTHONPATH=. .venv/bin/python docs/looks/make_looks.py [kind ...]
"""
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

KINDS = ("plain", "wood", "steak", "gold", "alloy", "porcelain", "bread")
HALF = 0.15  # the cube is [-0.15, 0.15]^3 at rest (30 cm: a loaf, a big steak, a block of wood)
CUT = 0.025  # cut across x at x = CUT
RES = (320, 240)


def fat_image(path: Path) -> None:
    """A marbling map: white where there is fat (a cap along one edge, veins through the meat)."""
    from sim.model.impurity import value_noise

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
    from render.fragfile import FragmentFrame
    from render.primitives import box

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


def main(kinds) -> int:
    from app.runtime import init_taichi

    init_taichi("cpu", None, "f32")
    from app.run.render_settings import layer_field
    from render.camera import Camera, Light
    from render.imageio import write_png
    from render.looks import Look
    from render.renderer import render_frame
    from render.style import Style

    fat = HERE / "steak_fat.png"
    if not fat.exists():
        fat_image(fat)
    frame = cut_cube()
    frame.positions[:, 1] += HALF  # standing on the ground
    frame.rest[:, 1] += HALF
    lo, hi = (-HALF, 0.0, -HALF), (HALF, 2 * HALF, HALF)
    camera = Camera(position=(0.375, 0.5, 0.85), target=(0.1, 0.125, 0.0), fov_deg=40.0)
    light = Light(direction=(-0.5, 1.0, 0.6))
    params = {"wood": {"axis": (0.0, 0.0, 1.0), "origin": (-0.22, 0.05, 0.0)},
              "bread": {"bounds_min": lo, "bounds_max": hi}}
    for kind in kinds:
        look = Look(kind, params.get(kind, {}))
        style = Style(surface_color=(0.62, 0.60, 0.56), interior_color=(0.80, 0.42, 0.20), looks=(look,),
                      background_top=(0.62, 0.70, 0.80), background_bottom=(0.92, 0.93, 0.95),
                      ground_color=(0.55, 0.55, 0.52))
        fields = None
        if kind == "steak":
            fields = {0: layer_field({"image": str(fat), "channel": "luminance", "invert": False, "gamma": 1.0,
                                      "projection": {"kind": "planar", "axis": "x", "lo": lo, "hi": hi}})}
        write_png(HERE / f"{kind}.png", render_frame(frame, camera, light, style, RES, fields=fields))
        print(f"wrote {HERE / f'{kind}.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:] or KINDS))
