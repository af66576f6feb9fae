"""Built-in solid shapes made from profiles, as signed distance functions in the shape's own frame
(sim.meshing.sdf gives the contract and the simple shapes): a fluted column, an ingot (a frustum
with rounded edges: a convex polytope), and the extrusion of a 2D outline."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fissure.sim.meshing import outline as outline2d
from fissure.sim.meshing.sdf import Shape, extrude_distance


@dataclass(frozen=True)
class Column(Shape):
    """A fluted column: a cylinder of `radius` and `height` with `flutes` semicircular grooves
    of radius `flute_radius` along it, their centres on the cylinder's surface."""

    radius: float
    height: float
    flutes: int
    flute_radius: float
    name = "column"

    def _section(self, x, z):
        d = np.hypot(x, z) - self.radius
        if self.flutes == 0:
            return d
        step = 2 * math.pi / self.flutes
        k = np.round(np.arctan2(z, x) / step)
        cx, cz = self.radius * np.cos(k * step), self.radius * np.sin(k * step)
        groove = np.hypot(x - cx, z - cz) - self.flute_radius
        return np.maximum(d, -groove)

    def sdf(self, p):
        return extrude_distance(self._section(p[:, 0], p[:, 2]), p[:, 1], self.height / 2)

    @property
    def half_extent(self):
        return np.array([self.radius, self.height / 2, self.radius])

    def _groove_lens(self) -> tuple[float, float, float]:
        """(area, arc of the cylinder removed, arc of the groove added) of one groove."""
        R, f = self.radius, self.flute_radius
        if self.flutes == 0:
            return 0.0, 0.0, 0.0
        alpha = math.acos(f / (2 * R))  # half-angle at the groove's centre
        beta = math.acos(1 - f**2 / (2 * R**2))  # half-angle at the column's axis
        lens = R**2 * (beta - math.sin(2 * beta) / 2) + f**2 * (alpha - math.sin(2 * alpha) / 2)
        return lens, 2 * beta * R, 2 * alpha * f

    @property
    def section_area(self) -> float:
        return math.pi * self.radius**2 - self.flutes * self._groove_lens()[0]

    @property
    def volume(self):
        return self.section_area * self.height

    @property
    def area(self):
        _, removed, added = self._groove_lens()
        perimeter = 2 * math.pi * self.radius + self.flutes * (added - removed)
        return 2 * self.section_area + perimeter * self.height

    def problems(self):
        if self.flutes > 0:
            limit = self.radius * math.sin(math.pi / self.flutes)
            if self.flute_radius >= limit:
                return [("flute_radius", f"must be < radius * sin(pi / flutes) = {limit:.6g} (grooves must not meet)")]
        return []


def _frustum(bottom_half, top_half, half_height) -> tuple[np.ndarray, np.ndarray]:
    """The 8 corners (bottom 4 then top 4, counter-clockwise seen from +y) and 6 quad faces
    (counter-clockwise seen from outside) of a frustum of a rectangular pyramid."""
    (bx, bz), (tx, tz), hy = bottom_half, top_half, half_height
    signs = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
    corners = [(sx * bx, -hy, sz * bz) for sx, sz in signs] + [(sx * tx, hy, sz * tz) for sx, sz in signs]
    faces = [(0, 1, 2, 3), (4, 7, 6, 5), (0, 4, 5, 1), (1, 5, 6, 2), (2, 6, 7, 3), (3, 7, 4, 0)]
    # the bottom is seen from -y: 0,1,2,3 runs clockwise from +y, so counter-clockwise from below
    return np.array(corners, dtype=np.float64), np.array(faces)


def _face_planes(corners, faces) -> tuple[np.ndarray, np.ndarray]:
    """Outward unit normals and offsets (n . x = d on the face) of convex planar faces."""
    p = corners[faces]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return n, np.einsum("ij,ij->i", n, p[:, 0])


def convex_polytope_sdf(points, corners, faces) -> np.ndarray:
    """Exact signed distance to a convex polytope given by its corners and convex faces: inside,
    minus the distance to the nearest face plane; outside, the distance to the nearest face
    polygon (its plane where the point projects inside it, else its nearest edge)."""
    n, d = _face_planes(corners, faces)
    plane = points @ n.T - d  # [p, f]
    inside_value = plane.max(axis=1)
    outside = inside_value > 0
    q = points[outside]
    best = np.full(len(q), np.inf)
    for f, face in enumerate(faces):
        ring = corners[face]
        edge_dist = np.full(len(q), np.inf)
        in_polygon = np.ones(len(q), dtype=bool)
        for k in range(len(face)):
            a, b = ring[k], ring[(k + 1) % len(face)]
            ab = b - a
            in_polygon &= np.einsum("j,ij->i", np.cross(n[f], ab), q - a) >= 0
            t = np.clip((q - a) @ ab / (ab @ ab), 0.0, 1.0)
            edge_dist = np.minimum(edge_dist, np.linalg.norm(q - (a + t[:, None] * ab), axis=1))
        best = np.minimum(best, np.where(in_polygon, np.abs(plane[outside, f]), edge_dist))
    out = inside_value.copy()
    out[outside] = best
    return out


@dataclass(frozen=True)
class Ingot(Shape):
    """A gold bar: a frustum of a rectangular pyramid (`bottom_size` at local y = -height/2,
    `top_size` at +height/2, each [x, z] full extents) with every edge and corner rounded by
    `corner_radius`: the polytope whose faces are the frustum's planes moved in by the radius,
    grown by a ball of that radius (its flat faces lie on the frustum's)."""

    bottom_size: tuple[float, float]
    top_size: tuple[float, float]
    height: float
    corner_radius: float
    name = "ingot"

    def _outer(self):
        return _frustum(np.asarray(self.bottom_size) / 2, np.asarray(self.top_size) / 2, self.height / 2)

    def _inner(self):
        """The corners of the inset polytope: every face plane moved in by corner_radius."""
        corners, faces = self._outer()
        n, d = _face_planes(corners, faces)
        d = d - self.corner_radius
        sides = [2, 3, 4, 5]  # -z, +x, +z, -x faces, in corner order
        inner = []
        for cap in (0, 1):  # bottom, top
            for k in range(4):
                rows = [cap, sides[(k - 1) % 4], sides[k]]
                inner.append(np.linalg.solve(n[rows], d[rows]))
        inner = np.array(inner)
        return inner, faces

    def sdf(self, p):
        inner, faces = self._inner()
        return convex_polytope_sdf(p, inner, faces) - self.corner_radius

    @property
    def half_extent(self):
        return np.array([max(self.bottom_size[0], self.top_size[0]) / 2, self.height / 2,
                         max(self.bottom_size[1], self.top_size[1]) / 2])

    def _steiner(self) -> tuple[float, float, float]:
        """(volume, area, integral of mean curvature) of the inner polytope."""
        inner, faces = self._inner()
        n, d = _face_planes(inner, faces)
        areas = [0.5 * float(np.linalg.norm(sum(np.cross(inner[f[k]], inner[f[(k + 1) % 4]]) for k in range(4))))
                 for f in faces]
        volume = sum(a * di for a, di in zip(areas, d)) / 3.0
        mean = 0.0
        for i in range(len(faces)):
            for j in range(i + 1, len(faces)):
                shared = set(faces[i]) & set(faces[j])
                if len(shared) == 2:
                    a, b = (inner[k] for k in shared)
                    exterior = math.acos(float(np.clip(n[i] @ n[j], -1.0, 1.0)))
                    mean += 0.5 * float(np.linalg.norm(b - a)) * exterior
        return volume, float(sum(areas)), mean

    @property
    def volume(self):
        v, s, m = self._steiner()
        r = self.corner_radius
        return v + s * r + m * r**2 + 4 / 3 * math.pi * r**3

    @property
    def area(self):
        _, s, m = self._steiner()
        r = self.corner_radius
        return s + 2 * m * r + 4 * math.pi * r**2

    def problems(self):
        inner, _ = self._inner()  # corners 0..3 bottom, 4..7 top, (-x,-z), (+x,-z), (+x,+z), (-x,+z)
        widths = [inner[1, 0] - inner[0, 0], inner[3, 2] - inner[0, 2], inner[5, 0] - inner[4, 0],
                  inner[7, 2] - inner[4, 2], inner[4, 1] - inner[0, 1]]
        if min(widths) < 0:
            return [("corner_radius", "is too large for the bar (the rounding of opposite edges would overlap)")]
        return []


@dataclass(frozen=True)
class Extrusion(Shape):
    """A 2D outline (loops of [a, b] points in the local x-z plane; a loop inside another is a
    hole) extruded over `thickness` along local y. Its sharp rims are chamfered by the mesher at
    the scale of a cell."""

    loops: tuple  # tuple of tuples of (a, b) pairs
    thickness: float
    name = "extrusion"

    def _arrays(self):
        return [np.asarray(p, dtype=np.float64) for p in self.loops]

    def sdf(self, p):
        ab = p[:, [0, 2]]
        unique, inverse = np.unique(ab, axis=0, return_inverse=True)  # lattice nodes share columns
        d2 = outline2d.signed_distance(unique, self._arrays())[inverse.reshape(-1)]
        return extrude_distance(d2, p[:, 1], self.thickness / 2)

    @property
    def bounds(self):
        lo, hi = outline2d.bounds(self._arrays())
        t = self.thickness / 2
        return np.array([lo[0], -t, lo[1]]), np.array([hi[0], t, hi[1]])

    @property
    def half_extent(self):
        lo, hi = self.bounds
        return np.maximum(-lo, hi)

    @property
    def volume(self):
        return outline2d.area(self._arrays()) * self.thickness

    @property
    def area(self):
        loops = self._arrays()
        return 2 * outline2d.area(loops) + outline2d.perimeter(loops) * self.thickness

    def problems(self):
        why = outline2d.problem(self._arrays())
        return [("outline", why)] if why else []
