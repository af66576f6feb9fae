"""Impurity maps (host, numpy): values in [0, 1] over an object's rest space, from images
projected onto it or from procedural fields, and what they do to strength and stiffness.

A layer's value v at a point weakens what is there: an edge's strength (sampled at its rest
midpoint) is multiplied by 1 + (strength_scale - 1) v and a tet's Young's modulus (sampled at its
centroid) by 1 + (stiffness_scale - 1) v; layers multiply. With the random graph
(sim.model.strength, docs/impurities.md) the strength effect is drawn per edge instead: an edge is weak
(its strength times strength_scale) with probability v.

Projections of a point p onto image coordinates (u, v) in [0, 1]^2 (u along the image's columns,
left to right; v along its rows, top to bottom), over the bounds [lo, hi] (the object's bounding
box unless given):
    planar along y    a top view: columns along +x, rows along +z
    planar along z    a front view: columns along +x, rows running down -y
    planar along x    a side view: columns along +z, rows running down -y
    planar along d    (any other direction) rows running down the part of -y across d (along +z
                      if d is vertical), columns along d x rows, so d = z is the front view
    cylindrical       about an axis through the bounds' centre: u = angle / 2 pi, v = height
                      along the axis, top (+axis) at v = 0
    spherical         about the bounds' centre: u = longitude / 2 pi, v = polar angle / pi from +y
    triplanar         the three planar views blended by position (weights |r_i|^4 of the point's
                      offset from the centre in half-extents, so each face shows its own view)
    volume            a stack of equally spaced slices along an axis (first slice at the low end),
                      each a planar view along that axis, sampled trilinearly
Images are sampled bilinearly at pixel centres (u = 0 is the centre of the first column), and
clamped at the borders."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fissure.sim.errors import SimInputError

PROJECTIONS = ("planar", "cylindrical", "spherical", "triplanar", "volume")
PROCEDURALS = ("gaussian_band", "noise")
AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}
# (columns, rows) of the named planar views
VIEWS = {"y": (AXES["x"], AXES["z"]), "z": (AXES["x"], -AXES["y"]), "x": (AXES["z"], -AXES["y"])}


def axis_vector(axis) -> np.ndarray:
    if isinstance(axis, str):
        return AXES[axis]
    v = np.asarray(axis, dtype=np.float64)
    norm = np.linalg.norm(v)
    if not (np.all(np.isfinite(v)) and norm > 0):
        raise SimInputError(f"axis {list(v)}: must be a finite, nonzero vector")
    return v / norm


def view_frame(axis) -> tuple[np.ndarray, np.ndarray]:
    """(column direction, row direction) of a planar view along `axis` (module docstring)."""
    if isinstance(axis, str):
        return VIEWS[axis]
    d = axis_vector(axis)
    down = -AXES["y"] + d[1] * d
    if np.linalg.norm(down) < 1e-9:  # looking straight down or up: rows along +z
        return VIEWS["y"]
    down /= np.linalg.norm(down)
    return np.cross(d, down), down


def _unit_range(values: np.ndarray, corners: np.ndarray) -> np.ndarray:
    lo, hi = corners.min(), corners.max()
    return (values - lo) / max(hi - lo, 1e-12)


def _box_corners(lo, hi) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def planar_uv(points, axis, lo, hi):
    cols, rows = view_frame(axis)
    corners = _box_corners(lo, hi)
    return _unit_range(points @ cols, corners @ cols), _unit_range(points @ rows, corners @ rows)


def _perpendicular(u: np.ndarray) -> np.ndarray:
    helper = AXES["z"] if abs(u[2]) < 0.9 else AXES["x"]
    p = np.cross(helper, u)
    return p / np.linalg.norm(p)


def cylindrical_uv(points, axis, lo, hi):
    u_axis = axis_vector(axis)
    centre = 0.5 * (np.asarray(lo) + np.asarray(hi))
    rel = points - centre
    e1 = _perpendicular(u_axis)
    e2 = np.cross(u_axis, e1)
    angle = np.mod(np.arctan2(rel @ e2, rel @ e1), 2 * np.pi)
    height = _unit_range(points @ u_axis, _box_corners(lo, hi) @ u_axis)
    return angle / (2 * np.pi), 1.0 - height


def spherical_uv(points, lo, hi):
    centre = 0.5 * (np.asarray(lo) + np.asarray(hi))
    rel = points - centre
    r = np.maximum(np.linalg.norm(rel, axis=1), 1e-300)
    longitude = np.mod(np.arctan2(rel[:, 0], rel[:, 2]), 2 * np.pi)
    polar = np.arccos(np.clip(rel[:, 1] / r, -1.0, 1.0))
    return longitude / (2 * np.pi), polar / np.pi


def bilinear(image: np.ndarray, u, v) -> np.ndarray:
    """image[H, W] (or [H, W, C]) at (u, v) in [0, 1]^2, pixel centres at the ends, clamped."""
    h, w = image.shape[:2]
    x = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0) * (w - 1)
    y = np.clip(np.asarray(v, dtype=np.float64), 0.0, 1.0) * (h - 1)
    x0 = np.minimum(np.floor(x).astype(np.int64), max(w - 2, 0))
    y0 = np.minimum(np.floor(y).astype(np.int64), max(h - 2, 0))
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    fx, fy = x - x0, y - y0
    if image.ndim == 3:
        fx, fy = fx[:, None], fy[:, None]
    top = image[y0, x0] * (1 - fx) + image[y0, x1] * fx
    bottom = image[y1, x0] * (1 - fx) + image[y1, x1] * fx
    return top * (1 - fy) + bottom * fy


@dataclass(frozen=True)
class Projection:
    kind: str
    axis: object = "y"  # "x" | "y" | "z" | a 3-vector
    lo: tuple = (0.0, 0.0, 0.0)  # bounds in rest space
    hi: tuple = (1.0, 1.0, 1.0)

    def __post_init__(self):
        if self.kind not in PROJECTIONS:
            raise SimInputError(f"projection {self.kind!r}: expected one of {', '.join(PROJECTIONS)}")
        if not np.all(np.asarray(self.hi) > np.asarray(self.lo)):
            raise SimInputError(f"projection bounds {list(self.lo)} .. {list(self.hi)}: must be a box of positive size")
        axis_vector(self.axis)

    def sample(self, image: np.ndarray, points) -> np.ndarray:
        """The image (a [H, W] or [H, W, C] plane, or a [D, H, W] volume) at rest points."""
        p = np.asarray(points, dtype=np.float64)
        lo, hi = np.asarray(self.lo, float), np.asarray(self.hi, float)
        if self.kind == "planar":
            return bilinear(image, *planar_uv(p, self.axis, lo, hi))
        if self.kind == "cylindrical":
            return bilinear(image, *cylindrical_uv(p, self.axis, lo, hi))
        if self.kind == "spherical":
            return bilinear(image, *spherical_uv(p, lo, hi))
        if self.kind == "triplanar":
            rel = (p - 0.5 * (lo + hi)) / (0.5 * (hi - lo))
            w = np.abs(rel) ** 4 + 1e-12
            w /= w.sum(axis=1, keepdims=True)
            views = [bilinear(image, *planar_uv(p, a, lo, hi)) for a in ("x", "y", "z")]
            if image.ndim == 3:
                return sum(w[:, i:i + 1] * views[i] for i in range(3))
            return sum(w[:, i] * views[i] for i in range(3))
        return self._volume(image, p, lo, hi)

    def _volume(self, stack: np.ndarray, p, lo, hi) -> np.ndarray:
        d = axis_vector(self.axis)
        depth = _unit_range(p @ d, _box_corners(lo, hi) @ d) * (len(stack) - 1)
        k0 = np.clip(np.floor(depth).astype(np.int64), 0, max(len(stack) - 2, 0))
        k1 = np.minimum(k0 + 1, len(stack) - 1)
        f = np.clip(depth - k0, 0.0, 1.0)
        u, v = planar_uv(p, self.axis, lo, hi)
        lower = np.empty(len(p))
        upper = np.empty(len(p))
        for k in np.unique(k0):
            sel = k0 == k
            lower[sel] = bilinear(stack[k], u[sel], v[sel])
        for k in np.unique(k1):
            sel = k1 == k
            upper[sel] = bilinear(stack[k], u[sel], v[sel])
        return lower * (1 - f) + upper * f


def gaussian_band(points, center, axis, width: float) -> np.ndarray:
    """exp(-d^2 / (2 width^2)) with d the distance from the plane through `center` across `axis`."""
    d = (np.asarray(points, dtype=np.float64) - np.asarray(center, dtype=np.float64)) @ axis_vector(axis)
    return np.exp(-0.5 * (d / width) ** 2)


def _lattice_values(ijk: np.ndarray, seed: int) -> np.ndarray:
    """A deterministic uniform value in [0, 1) per integer lattice point (a 64-bit hash)."""
    salt = np.full(ijk.shape[:-1], seed & 0xFFFFFFFF, dtype=np.uint64)  # arrays wrap silently; scalars warn
    h = (ijk[..., 0].astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15)
         ^ ijk[..., 1].astype(np.uint64) * np.uint64(0xC2B2AE3D27D4EB4F)
         ^ ijk[..., 2].astype(np.uint64) * np.uint64(0x165667B19E3779F9)
         ^ salt * np.uint64(0x27D4EB2F165667C5))
    h ^= h >> np.uint64(33)
    h *= np.uint64(0xFF51AFD7ED558CCD)
    h ^= h >> np.uint64(33)
    return (h >> np.uint64(11)).astype(np.float64) / float(1 << 53)


def value_noise(points, scale: float, octaves: int, seed: int) -> np.ndarray:
    """Fractal value noise in [0, 1]: octaves of smoothly interpolated lattice values (feature
    size `scale`, halving per octave, amplitude halving), seeded and independent of the mesh."""
    p = np.asarray(points, dtype=np.float64)
    total = np.zeros(len(p))
    norm = 0.0
    for octave in range(octaves):
        q = p / (scale / 2**octave)
        base = np.floor(q).astype(np.int64)
        f = q - base
        s = f * f * (3 - 2 * f)  # smoothstep weights
        acc = np.zeros(len(p))
        for corner in range(8):
            offset = np.array([(corner >> 2) & 1, (corner >> 1) & 1, corner & 1])
            w = np.prod(np.where(offset, s, 1 - s), axis=1)
            acc += w * _lattice_values(base + offset, seed + 7919 * octave)
        amplitude = 0.5**octave
        total += amplitude * acc
        norm += amplitude
    return total / norm


@dataclass
class Layer:
    """One impurity layer: how to evaluate it at rest points, and what it does."""

    strength_scale: float = 1.0
    stiffness_scale: float = 1.0
    image: np.ndarray | None = None  # [H, W] plane or [D, H, W] volume, values in [0, 1]
    projection: Projection | None = None
    procedural: str = ""  # "gaussian_band" | "noise" when there is no image
    center: tuple = (0.0, 0.0, 0.0)  # gaussian_band (absolute, rest space)
    axis: object = "y"  # gaussian_band: across the band
    width: float = 0.1  # gaussian_band (m)
    scale: float = 0.1  # noise feature size (m)
    octaves: int = 3
    seed: int = 0  # noise

    def values(self, points) -> np.ndarray:
        if self.image is not None:
            return np.clip(self.projection.sample(self.image, points), 0.0, 1.0)
        if self.procedural == "gaussian_band":
            return gaussian_band(points, self.center, self.axis, self.width)
        if self.procedural == "noise":
            return value_noise(points, self.scale, self.octaves, self.seed)
        raise SimInputError(f"impurity layer: neither an image nor a procedural field ({self.procedural!r})")


@dataclass
class Binding:
    """A layer and the tets (of one object) it applies to."""

    tets: np.ndarray  # int64 tet ids
    layer: Layer

    def shifted(self, offset: int) -> "Binding":
        return Binding(self.tets + offset, self.layer)


def tet_stiffness(n_tets: int, centroids: np.ndarray, bindings: list[Binding]) -> np.ndarray:
    """Per-tet factor on Young's modulus: prod over layers of 1 + (stiffness_scale - 1) v."""
    out = np.ones(n_tets)
    for b in bindings:
        if b.layer.stiffness_scale != 1.0:
            out[b.tets] *= 1.0 + (b.layer.stiffness_scale - 1.0) * b.layer.values(centroids[b.tets])
    return out
