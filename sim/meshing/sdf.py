"""Built-in solid shapes as signed distance functions (negative inside), in the shape's own
frame: centred on the origin, its axis (cylinders, tubes, discs, columns, ingots, extrusions)
along local +y. sim.meshing.stuffing meshes them; app places the mesh (centre, axis). The shapes
made from profiles (column, ingot, extrusion) are in sim.meshing.sdf_profiles.

Each shape knows its analytic volume and surface area (so a mesh can be checked against it and
its tet count predicted), its half extents (the box the lattice must cover), and which of its
dimensions are inconsistent (`problems()`: (key, what is wrong) pairs, for the scene loader)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def extrude_distance(d2: np.ndarray, y: np.ndarray, half: float) -> np.ndarray:
    """Exact distance of the prism {2D region with distance d2} x [-half, half] along y."""
    wx, wy = d2, np.abs(y) - half
    return np.minimum(np.maximum(wx, wy), 0.0) + np.hypot(np.maximum(wx, 0.0), np.maximum(wy, 0.0))


def radial_distance(p: np.ndarray) -> np.ndarray:
    """Distance from the local y axis."""
    return np.hypot(p[:, 0], p[:, 2])


class Shape:
    """Interface of an SDF shape (frozen dataclasses below)."""

    name = ""

    def sdf(self, p: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    @property
    def half_extent(self) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    @property
    def volume(self) -> float:  # pragma: no cover - interface
        raise NotImplementedError

    @property
    def area(self) -> float:  # pragma: no cover - interface
        raise NotImplementedError

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The local box (lo, hi) that holds the shape."""
        e = self.half_extent
        return -e, e

    def problems(self) -> list[tuple[str, str]]:
        return []


@dataclass(frozen=True)
class Sphere(Shape):
    radius: float
    name = "sphere"

    def sdf(self, p):
        return np.linalg.norm(p, axis=1) - self.radius

    @property
    def half_extent(self):
        return np.full(3, self.radius)

    @property
    def volume(self):
        return 4.0 / 3.0 * math.pi * self.radius**3

    @property
    def area(self):
        return 4.0 * math.pi * self.radius**2


@dataclass(frozen=True)
class Box(Shape):
    """An axis-aligned box (app meshes `shape = "box"` with sim.model.mesh.box_bcc, which keeps its
    faces exactly; this SDF is for comparisons)."""

    size: tuple[float, float, float]
    name = "box"

    def sdf(self, p):
        q = np.abs(p) - np.asarray(self.size) / 2
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)

    @property
    def half_extent(self):
        return np.asarray(self.size, dtype=np.float64) / 2

    @property
    def volume(self):
        return float(np.prod(self.size))

    @property
    def area(self):
        a, b, c = self.size
        return 2.0 * (a * b + b * c + c * a)


@dataclass(frozen=True)
class RoundedBox(Shape):
    """A box of full extents `size` whose edges and corners are rounded with `corner_radius`."""

    size: tuple[float, float, float]
    corner_radius: float
    name = "rounded_box"

    def sdf(self, p):
        q = np.abs(p) - (np.asarray(self.size) / 2 - self.corner_radius)
        return (np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)) - self.corner_radius

    @property
    def half_extent(self):
        return np.asarray(self.size, dtype=np.float64) / 2

    @property
    def _inner(self):
        return [s - 2 * self.corner_radius for s in self.size]

    @property
    def volume(self):  # Steiner: V + S r + M r^2 + 4/3 pi r^3 of the inner box
        a, b, c = self._inner
        r = self.corner_radius
        return a * b * c + 2 * (a * b + b * c + c * a) * r + math.pi * (a + b + c) * r**2 + 4 / 3 * math.pi * r**3

    @property
    def area(self):
        a, b, c = self._inner
        r = self.corner_radius
        return 2 * (a * b + b * c + c * a) + 2 * math.pi * (a + b + c) * r + 4 * math.pi * r**2

    def problems(self):
        limit = min(self.size) / 2
        if self.corner_radius > limit:
            return [("corner_radius", f"must be <= half the smallest size ({limit:.6g})")]
        return []


@dataclass(frozen=True)
class Cylinder(Shape):
    radius: float
    height: float
    name = "cylinder"

    def sdf(self, p):
        return extrude_distance(radial_distance(p) - self.radius, p[:, 1], self.height / 2)

    @property
    def half_extent(self):
        return np.array([self.radius, self.height / 2, self.radius])

    @property
    def volume(self):
        return math.pi * self.radius**2 * self.height

    @property
    def area(self):
        return 2 * math.pi * self.radius * (self.radius + self.height)


@dataclass(frozen=True)
class Tube(Shape):
    """A hollow cylinder: outer `radius`, bore `inner_radius`, length `height`."""

    radius: float
    inner_radius: float
    height: float
    name = "tube"

    def sdf(self, p):
        mid, half_wall = (self.radius + self.inner_radius) / 2, (self.radius - self.inner_radius) / 2
        return extrude_distance(np.abs(radial_distance(p) - mid) - half_wall, p[:, 1], self.height / 2)

    @property
    def half_extent(self):
        return np.array([self.radius, self.height / 2, self.radius])

    @property
    def volume(self):
        return math.pi * (self.radius**2 - self.inner_radius**2) * self.height

    @property
    def area(self):
        R, r = self.radius, self.inner_radius
        return 2 * math.pi * (R**2 - r**2) + 2 * math.pi * (R + r) * self.height

    def problems(self):
        if self.inner_radius >= self.radius:
            return [("inner_radius", f"must be < radius ({self.radius:.6g})")]
        return []


@dataclass(frozen=True)
class Disc(Shape):
    """A coin or puck: a cylinder of `radius` and thickness `height` with its rim rounded by
    `corner_radius`."""

    radius: float
    height: float
    corner_radius: float
    name = "disc"

    def sdf(self, p):
        r = self.corner_radius
        return extrude_distance(radial_distance(p) - (self.radius - r), p[:, 1], self.height / 2 - r) - r

    @property
    def half_extent(self):
        return np.array([self.radius, self.height / 2, self.radius])

    @property
    def volume(self):  # Pappus: 2 pi * (first moment of the half profile about the axis)
        R, H, r = self.radius, self.height, self.corner_radius
        corner = r**2 * (R - r / 2) - math.pi * r**2 / 4 * (R - r + 4 * r / (3 * math.pi))
        return 2 * math.pi * (R**2 * H / 2 - 2 * corner)

    @property
    def area(self):
        R, H, r = self.radius, self.height, self.corner_radius
        arcs = 2 * (2 * math.pi * (math.pi * r / 2) * (R - r + 2 * r / math.pi))
        return 2 * math.pi * (R - r) ** 2 + 2 * math.pi * R * (H - 2 * r) + arcs

    def problems(self):
        limit = min(self.radius, self.height / 2)
        if self.corner_radius > limit:
            return [("corner_radius", f"must be <= the smaller of radius and height / 2 ({limit:.6g})")]
        return []


# ---------------------------------------------------------------------------------------------
# placing a shape's frame in the world

# for a named axis, the world directions of local x, y (the axis) and z: the outline's first
# coordinate runs along local x, its second along local z (axis y: [x, z]; z: [x, y]; x: [y, z])
_NAMED_FRAMES = {
    "y": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    "z": ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
    "x": ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
}


def axis_frame(axis) -> np.ndarray:
    """[3, 3] rows: the world directions of the shape's local x, y and z, local y along `axis`
    ("x", "y", "z" or a nonzero vector). Named axes give permutations (exact); a vector gives a
    rotation whose local x is the world axis least aligned with it, made perpendicular."""
    if isinstance(axis, str):
        return np.array(_NAMED_FRAMES[axis])
    y = np.asarray(axis, dtype=np.float64)
    y = y / np.linalg.norm(y)
    e = np.eye(3)[int(np.argmin(np.abs(y)))]
    x = e - (e @ y) * y
    x /= np.linalg.norm(x)
    return np.stack([x, y, np.cross(x, y)])


def closest_on_surface(shape: Shape, points: np.ndarray, step: float, iterations: int = 4) -> np.ndarray:
    """The points moved onto the shape's zero level set along its gradient (central differences of
    width `step`): p <- p - d(p) grad d / |grad d|^2, exact in one iteration for a true distance,
    converging for the others (the shape's own frame); a point stops once |d| is below step / 100."""
    p = np.array(points, dtype=np.float64)
    offsets = np.eye(3) * step
    active = np.arange(len(p))
    for _ in range(iterations):
        q = p[active]
        d = shape.sdf(q)
        going = np.abs(d) > 1e-2 * step
        active, q, d = active[going], q[going], d[going]
        if not len(active):
            break
        grad = np.stack([shape.sdf(q + offsets[k]) - shape.sdf(q - offsets[k]) for k in range(3)], axis=1) / (2 * step)
        norm2 = np.einsum("pd,pd->p", grad, grad)
        ok = norm2 > 1e-12
        p[active[ok]] = q[ok] - (d[ok] / norm2[ok])[:, None] * grad[ok]
    return p
