"""Colliders as triangle meshes for the frames: one FragmentFrame per frame (fragment id = the
collider's index), written to colliders/NNNN.ply beside the fragment files and drawn in the
collider colour. Box and wedge faces get their own vertices so they shade flat."""
from __future__ import annotations

import numpy as np

from fissure.render.fragfile import FragmentFrame
from fissure.render.primitives import box, sphere

PLANE_SIDE = 1.0  # m, the square a plane collider is drawn as (it is infinite)


def _flat(points, faces):
    points, faces = np.asarray(points, float), np.asarray(faces, np.int64)
    return points[faces].reshape(-1, 3), np.arange(3 * len(faces)).reshape(-1, 3)


def _wedge(length, height, width):
    """The wedge of sim.terms.contact.colliders in its local frame: edge along x at y = -height/2."""
    hx, hy, hz = 0.5 * length, 0.5 * height, 0.5 * width
    p = np.array([[-hx, -hy, 0], [hx, -hy, 0], [-hx, hy, -hz], [hx, hy, -hz], [-hx, hy, hz], [hx, hy, hz]], float)
    faces = [(2, 4, 5), (2, 5, 3),  # back (+y)
             (0, 2, 3), (0, 3, 1),  # the -z side
             (0, 1, 5), (0, 5, 4),  # the +z side
             (0, 4, 2), (1, 3, 5)]  # the ends
    return _flat(p, faces)


def _cylinder(radius, length, segments=32):
    a = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([radius * np.cos(a), np.zeros(segments), -radius * np.sin(a)], axis=1)
    top, bottom = ring + [0, 0.5 * length, 0], ring - [0, 0.5 * length, 0]
    points = np.concatenate([top, bottom, [[0, 0.5 * length, 0], [0, -0.5 * length, 0]]])
    j, k = np.arange(segments), (np.arange(segments) + 1) % segments
    faces = np.concatenate([
        np.stack([j, segments + j, segments + k], 1), np.stack([j, segments + k, k], 1),
        np.stack([np.full(segments, 2 * segments), j, k], 1),
        np.stack([np.full(segments, 2 * segments + 1), segments + k, segments + j], 1)])
    return points, faces


def local_mesh(collider):
    """(points, triangles) of the collider's shape in its own frame, outward counter-clockwise."""
    s = np.asarray(collider.size, float)
    if collider.shape == "box":
        f = box(-0.5 * s, 0.5 * s)
        return _flat(f.positions, f.faces)
    if collider.shape == "sphere":
        f = sphere((0.0, 0.0, 0.0), s[0], 12, 24)
        return f.positions.astype(float), f.faces
    if collider.shape == "cylinder":
        return _cylinder(s[0], s[1])
    if collider.shape == "wedge":
        return _wedge(*s)
    half = 0.5 * PLANE_SIDE
    return np.array([[-half, 0, -half], [-half, 0, half], [half, 0, half], [half, 0, -half]], float), \
        np.array([[0, 1, 2], [0, 2, 3]])


def collider_frame(colliders, time: float, frame: int, clamps=(), props=()) -> FragmentFrame:
    """Every collider at `time`, then the scene's props (app.scene.specs.PropSpec) and the
    constraints' clamps (app.run.clamps), as one frame (fragment id: the shape's place in that
    order)."""
    from fissure.app.run.clamps import clamp_parts

    points, faces, ids, offset = [], [], [], 0
    shapes = [(p @ c.rotation_matrix().T + c.center_at(time), f) for c in (*colliders, *props)
              for p, f in [local_mesh(c)]]
    shapes += clamp_parts(list(clamps), time)
    for j, (p, f) in enumerate(shapes):
        points.append(p)
        faces.append(np.asarray(f) + offset)
        ids.append(np.full(len(p), j))
        offset += len(p)
    if not points:
        return FragmentFrame(np.zeros((0, 3)), np.zeros((0, 3)), [], np.zeros((0, 3)), frame=frame, time=time)
    pts = np.concatenate(points)
    return FragmentFrame(pts, pts, np.concatenate(ids), np.concatenate(faces), frame=frame, time=time)
