"""A hand drawn where a constraint holds the end of a solid (`[render] clamp_style = "hand"`): a
grip that holds most of a loaf's or a pizza's half would hide it inside a clamp's box, so it is
drawn as a hand instead: the palm on top of the held part next to its free end, four fingers over
that end and down its face, the thumb along the top, the forearm rising from the wrist and leaning outwards. It is
drawn only: the constraint holds its nodes as it always does. Sizes are a real hand's (a 9 cm
palm), smaller where the held part is narrower. Closed tubes and boxes with shared corners, so
that the renderer shades them smooth."""
from __future__ import annotations

import numpy as np

PALM = (0.10, 0.09, 0.028)  # m: length (to the fingers), width, thickness of a real palm
FINGER_RADIUS, THUMB_RADIUS, ARM_RADIUS = 0.0085, 0.011, 0.022
ARM_LENGTH = 0.16
SIDES = 12  # of a tube's cross-section


def tube(a, b, radius: float, sides: int = SIDES) -> tuple[np.ndarray, np.ndarray]:
    """(points, triangles) of a closed cylinder from a to b, outward counter-clockwise."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    axis = (b - a) / np.linalg.norm(b - a)
    helper = np.array([1.0, 0, 0]) if abs(axis[0]) < 0.9 else np.array([0, 1.0, 0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    t = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    ring = radius * (np.cos(t)[:, None] * u + np.sin(t)[:, None] * v)
    points = np.concatenate([a + ring, b + ring, [a, b]])
    i = np.arange(sides)
    j = (i + 1) % sides
    bottom, top = 2 * sides, 2 * sides + 1
    faces = np.concatenate([np.stack([i, j, sides + j], -1), np.stack([i, sides + j, sides + i], -1),
                            np.stack([np.full(sides, bottom), j, i], -1),
                            np.stack([np.full(sides, top), sides + i, sides + j], -1)])
    return points, faces


def slab(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """(points, triangles) of an axis-aligned box with 8 shared corners."""
    from fissure.render.primitives import box

    frame = box(lo, hi)
    return frame.positions.astype(float), frame.faces.astype(np.int64)


def end_axis(held: np.ndarray, lo_obj: np.ndarray, hi_obj: np.ndarray) -> tuple[int, int] | None:
    """(axis, side) of the held part's free end: the horizontal axis (x or z) along which the held
    nodes reach the object's outside on one side only, and that side (-1 or +1); None if none does."""
    tol = 1e-3 * float((hi_obj - lo_obj).max())
    found = []
    for k in (0, 2):
        low, high = held[:, k].min() <= lo_obj[k] + tol, held[:, k].max() >= hi_obj[k] - tol
        if low != high:
            found.append(((held[:, k].max() - held[:, k].min()) / (hi_obj[k] - lo_obj[k]), k, -1 if low else 1))
    return min(found)[1:] if found else None


def hand(held: np.ndarray, lo_obj: np.ndarray, hi_obj: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(points, triangles) at rest of a hand gripping the held nodes' free end (end_axis), None
    where the held part has no free end."""
    end = end_axis(held, lo_obj, hi_obj)
    if end is None:
        return None
    k, side = end
    j = 2 - k  # the other horizontal axis: across the hand
    lo_h, hi_h = held.min(axis=0), held.max(axis=0)
    scale = min(1.0, 0.8 * (hi_h[j] - lo_h[j]) / PALM[1], 0.8 * (hi_h[k] - lo_h[k]) / PALM[0])
    length, width, thick = (scale * s for s in PALM)
    r_finger, r_thumb, r_arm = (scale * r for r in (FINGER_RADIUS, THUMB_RADIUS, ARM_RADIUS))
    face_k = hi_h[k] if side > 0 else lo_h[k]  # the end's face
    outer = face_k - side * 0.2 * length  # the palm's edge next to the end
    inner = outer - side * length
    mid_j = 0.5 * (lo_h[j] + hi_h[j])
    under = (np.abs(held[:, j] - mid_j) <= 0.5 * width) & ((held[:, k] - inner) * (held[:, k] - outer) <= 0)
    top = float(held[under, 1].max() if under.any() else hi_h[1])
    drop = min(0.05 * scale, 0.6 * (top - lo_h[1]))  # how far the fingers reach down the end's face

    def point(along_k, along_j, y):
        p = np.zeros(3)
        p[k], p[j], p[1] = along_k, along_j, y
        return p

    parts = [slab(np.minimum(point(inner, mid_j - 0.5 * width, top), point(outer, mid_j + 0.5 * width, top + thick)),
                  np.maximum(point(inner, mid_j - 0.5 * width, top), point(outer, mid_j + 0.5 * width, top + thick)))]
    for offset in (-1.5, -0.5, 0.5, 1.5):
        c = mid_j + offset * 0.25 * width
        knuckle = point(outer - side * r_finger, c, top + r_finger)
        tip_top = point(face_k + side * r_finger, c, top + r_finger)
        parts += [tube(knuckle, tip_top, r_finger), tube(tip_top, tip_top - point(0, 0, drop), r_finger)]
    thumb_j = mid_j + 0.5 * width + r_thumb
    parts.append(tube(point(0.5 * (inner + outer), thumb_j, top + r_thumb),
                      point(inner - side * 0.3 * length, thumb_j - 0.1 * width, top + r_thumb), r_thumb))
    wrist = point(inner + side * 0.15 * length, mid_j, top + 0.5 * thick)
    rise = np.zeros(3)
    rise[k], rise[1] = side * 0.5, 1.0  # up and out, as a hand pulling the end away
    parts.append(tube(wrist, wrist + scale * ARM_LENGTH * rise / np.linalg.norm(rise), r_arm))
    offsets = np.cumsum([0] + [len(p) for p, _ in parts[:-1]])
    return (np.concatenate([p for p, _ in parts]),
            np.concatenate([np.asarray(f, np.int64) + o for (_, f), o in zip(parts, offsets)]))
