"""A kinematic collider as a scene declares it (a `[[colliders]]` table): its shape, size and path
(host, numpy: no Taichi, so that a scene can be checked without compiling anything). The term
that pushes the solids with it is sim.terms.contact.colliders."""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from fissure.sim.keys import ABSENT, Choice, Keyframes, KeyProblem, Real, Text, Vector, key

SHAPES = ("plane", "box", "sphere", "cylinder", "wedge")
# the size components each shape uses (they must be > 0)
SIZE_COMPONENTS = {"box": (0, 1, 2), "sphere": (0,), "cylinder": (0, 1), "wedge": (0, 1, 2), "plane": ()}
EDGE_RADIUS = 0.5  # element sizes: box and wedge edges are rounded (smooth contact normals)

_VEC3 = Vector(3, Real())
_SHAPE_DOC = (
    "in the collider's own frame, solid inside: plane = the half-space below local y = 0 (tilt it with "
    "`rotation` for an incline); box = `size` its full extents; sphere = radius `size[0]`; cylinder = radius "
    "`size[0]`, length `size[1]` along local y; wedge = a triangular prism along local x of length `size[0]`, "
    "its edge at local y = -`size[1]`/2 and its back at +`size[1]`/2 with width `size[2]` along local z "
    "(pointing down: it splits what it is pushed into)")


MAX_COLLIDERS = 8  # the collider term's buffers (sim.terms.contact.colliders)


@dataclass(frozen=True)
class Collider:
    """[[colliders]]: a rigid shape moving along a prescribed path (sim.terms.contact.colliders)."""

    MAX_ITEMS: ClassVar[int] = MAX_COLLIDERS  # [[colliders]] tables a scene may have

    shape: str = key(rule=Choice(SHAPES), aliases=("type", "kind"), doc=_SHAPE_DOC)
    center: tuple = key((0.0, 0.0, 0.0), _VEC3, ("position", "centre"),
                        doc="position at t = 0 (m); not with `keyframes`")
    size: tuple | None = key(None, Vector(3, Real(ge=0)), ("dimensions", "extent"),
                             doc="dimensions (m) as `shape` says; unused components are ignored",
                             default_text="**required** but for planes",
                             range_text="each >= 0; the components the shape uses > 0")
    rotation: tuple = key((0.0, 0.0, 0.0), _VEC3, ("rotate", "euler"),
                          doc="degrees about x, then y, then z (local to world); fixed over time")
    velocity: tuple = key((0.0, 0.0, 0.0), _VEC3, ("speed", "v"), doc="constant velocity (m/s); not with `keyframes`")
    keyframes: tuple = key((), Keyframes(), ("path", "keys"),
                           doc="the centre at given times (s, m), linear in between, held before the first and "
                               "after the last", default_text="none")
    friction: float = key(0.5, Real(ge=0), ("mu",), doc="Coulomb friction coefficient against the solids")
    stiffness: float = key(1.0, Real(gt=0), ("penalty",),
                           doc="scales the penalty, `max(100 m_i / dt^2, E h)` per node (E: the stiffest "
                               "material's Young's modulus, h: the mean edge length)")
    edge_radius: float | None = key(None, Real(ge=0), ("rounding", "fillet"),
                                    doc="box and wedge edges are rounded by this (at most half the shape's thinnest "
                                        "half-extent or inradius), so that the contact normal turns smoothly around "
                                        "an edge", default_text="half the mean edge length")
    name: str = key("", Text(nonempty=True), doc="name in messages", default_text='`"collider<i>"`',
                    range_text="non-empty, unique")

    def __post_init__(self):
        if self.shape not in SHAPES:
            raise ValueError(f"collider shape {self.shape!r}: expected one of {', '.join(SHAPES)}")
        if self.keyframes:  # the first keyframe is the start
            object.__setattr__(self, "center", tuple(self.keyframes[0][1:]))

    def check_keys(self, given) -> None:
        """The size components the shape uses are given and > 0; a path is keyframes or a
        centre and velocity, not both (sim.keys.KeyProblem)."""
        check_size(self.shape, self.size)
        for other in ("velocity", "center"):
            if self.keyframes and other in given:
                raise KeyProblem("keyframes", f"give keyframes or {other}, not both (the first keyframe is the start)",
                                 self.keyframes)

    @property
    def extent(self) -> np.ndarray:
        """The size (zeros where none is given: a plane)."""
        return np.zeros(3) if self.size is None else np.asarray(self.size, dtype=np.float64)

    def center_at(self, t: float) -> np.ndarray:
        if self.keyframes:
            k = np.asarray(self.keyframes, dtype=np.float64)
            return np.array([np.interp(t, k[:, 0], k[:, j]) for j in (1, 2, 3)])
        return np.asarray(self.center, dtype=np.float64) + t * np.asarray(self.velocity, dtype=np.float64)

    def rotation_matrix(self) -> np.ndarray:
        return euler_rotation(self.rotation)

    def edge_radius_for(self, length_scale: float) -> float:
        """The rounding of box and wedge edges: the given one or EDGE_RADIUS element sizes, at
        most half the shape's smallest half-extent (or inradius)."""
        s = self.extent
        if self.shape == "wedge":
            h, w = s[1], s[2]
            thinnest = 0.5 * w * h / (0.5 * w + np.hypot(h, 0.5 * w))
        else:
            thinnest = 0.5 * float(s.min())
        r = EDGE_RADIUS * length_scale if self.edge_radius is None else self.edge_radius
        return float(min(r, 0.5 * thinnest)) if self.shape in ("box", "wedge") else 0.0

    def bounding_radius(self) -> float:
        s = self.extent
        if self.shape == "plane":
            return np.inf
        if self.shape == "sphere":
            return float(s[0])
        if self.shape == "cylinder":
            return float(np.hypot(s[0], 0.5 * s[1]))
        return float(0.5 * np.linalg.norm(s))


def check_size(shape: str, size) -> None:
    """The size components `shape` uses are given and > 0 (sim.keys.KeyProblem on `size`)."""
    need = SIZE_COMPONENTS[shape]
    if need and size is None:
        raise KeyProblem("size", f"missing (a {shape} needs it: docs/scenes.md)", ABSENT)
    if need and not all(size[k] > 0 for k in need):
        raise KeyProblem("size", f"a {shape} needs components {', '.join(str(k + 1) for k in need)} > 0", size)


def euler_rotation(degrees) -> np.ndarray:
    """Local to world: degrees about x, then y, then z."""
    ax, ay, az = np.radians(degrees)
    rx = np.array([[1, 0, 0], [0, np.cos(ax), -np.sin(ax)], [0, np.sin(ax), np.cos(ax)]])
    ry = np.array([[np.cos(ay), 0, np.sin(ay)], [0, 1, 0], [-np.sin(ay), 0, np.cos(ay)]])
    rz = np.array([[np.cos(az), -np.sin(az), 0], [np.sin(az), np.cos(az), 0], [0, 0, 1]])
    return rz @ ry @ rx
