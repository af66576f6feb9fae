"""Small closed (or flat) triangle meshes as FragmentFrames, outward counter-clockwise: the test
scenes of the renderer's tests and benchmark, and a quick way to look at a camera set-up."""
from __future__ import annotations

import numpy as np

from fissure.render.fragfile import FragmentFrame


def mesh_frame(points, faces, fragment: int = 0, crack: int = 0) -> FragmentFrame:
    points = np.asarray(points, np.float32)
    n = len(points)
    faces = np.asarray(faces, np.int32).reshape(-1, 3)
    return FragmentFrame(points, points, np.full(n, fragment), faces, face_crack=np.full(len(faces), crack))


def box(lo, hi, fragment: int = 0, crack: int = 0) -> FragmentFrame:
    """Axis-aligned box, 8 shared corners, 12 triangles."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    corner = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]  # index 4x+2y+z
    faces = [tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))]
    return mesh_frame(lo + corner * (hi - lo), faces, fragment, crack)


def quad(centre, half_u, half_v, fragment: int = 0, crack: int = 0) -> FragmentFrame:
    """Flat parallelogram centre +- half_u +- half_v; its normal is half_u x half_v."""
    c, u, v = (np.asarray(a, float) for a in (centre, half_u, half_v))
    return mesh_frame([c - u - v, c + u - v, c + u + v, c - u + v], [(0, 1, 2), (0, 2, 3)], fragment, crack)


def sphere(centre, radius: float, n_lat: int, n_lon: int, fragment: int = 0, crack: int = 0) -> FragmentFrame:
    """UV sphere: 2 n_lon (n_lat - 1) triangles (pole fans included)."""
    theta = np.linspace(0, np.pi, n_lat + 1)[1:-1]
    phi = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    ring = np.stack([np.sin(t) * np.cos(p), np.cos(t), -np.sin(t) * np.sin(p)], axis=-1).reshape(-1, 3)
    points = np.concatenate([ring, [[0, 1, 0], [0, -1, 0]]])
    north, south = len(ring), len(ring) + 1
    i, j = np.meshgrid(np.arange(n_lat - 2), np.arange(n_lon), indexing="ij")
    a, b = i * n_lon + j, i * n_lon + (j + 1) % n_lon
    c, d = a + n_lon, b + n_lon
    j = np.arange(n_lon)
    last = (n_lat - 2) * n_lon
    faces = np.concatenate([
        np.stack([a, c, d], -1).reshape(-1, 3), np.stack([a, d, b], -1).reshape(-1, 3),
        np.stack([np.full(n_lon, north), j, (j + 1) % n_lon], -1),
        np.stack([np.full(n_lon, south), last + (j + 1) % n_lon, last + j], -1)])
    return mesh_frame(np.asarray(centre) + radius * points, faces, fragment, crack)


def merge(*frames: FragmentFrame, frame: int = 0, time: float = 0.0) -> FragmentFrame:
    """One frame holding all the given meshes (their fragment ids and crack flags kept)."""
    offsets = np.cumsum([0] + [len(f.positions) for f in frames[:-1]])
    return FragmentFrame(
        positions=np.concatenate([f.positions for f in frames]), rest=np.concatenate([f.rest for f in frames]),
        fragment=np.concatenate([f.fragment for f in frames]),
        faces=np.concatenate([f.faces + off for f, off in zip(frames, offsets)]),
        face_crack=np.concatenate([f.face_crack for f in frames]),
        face_material=np.concatenate([f.face_material for f in frames]), frame=frame, time=time)
