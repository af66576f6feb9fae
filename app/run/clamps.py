"""The constraints' held ends drawn as clamps (`[render] clamps`), so that a solid held by a
constraint is seen held by something: each constraint's held nodes of each object, at rest, boxed,
the box standing out of the object by a jaw's thickness wherever the held part reaches the object's
outside (so that it grips the end, not the middle), and carried as the constraint carries its
nodes (a kinematic constraint's motion, exactly; a released one is no longer drawn). They are
drawn in the colliders' colour and written to the colliders' files, after the colliders."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fissure.render.primitives import box

JAW = 0.2  # of the object's smallest extent: how far a clamp stands out of it


@dataclass(frozen=True)
class Clamp:
    constraint: object  # sim.model.constraints.Constraint
    lo: np.ndarray  # the box at rest
    hi: np.ndarray

    def corners_at(self, time: float) -> np.ndarray | None:
        """The box's 8 corners (render.primitives.box's order) at `time`; None once released."""
        c = self.constraint
        if c.type == "kinematic" and time > c.until:
            return None
        return c.moved(box(self.lo, self.hi).positions, time)


def clamps(constraints, mesh) -> list[Clamp]:
    """A clamp per constraint and object it holds nodes of (mesh: the merged mesh as built)."""
    out = []
    X = mesh.X
    bounds = mesh.object_nodes if mesh.object_nodes is not None else np.array([0, len(X)])
    for c in constraints:
        inside = np.all((X >= np.asarray(c.region_min)) & (X <= np.asarray(c.region_max)), axis=1)
        for first, stop in zip(bounds[:-1], bounds[1:]):
            held = X[first:stop][inside[first:stop]]
            if not len(held):
                continue
            whole = X[first:stop]
            lo_obj, hi_obj = whole.min(axis=0), whole.max(axis=0)
            lo, hi = held.min(axis=0), held.max(axis=0)
            jaw = JAW * float((hi_obj - lo_obj).min())
            tol = 1e-3 * float((hi_obj - lo_obj).max())
            out.append(Clamp(c, np.where(lo <= lo_obj + tol, lo - jaw, lo), np.where(hi >= hi_obj - tol, hi + jaw, hi)))
    return out


def clamp_parts(items: list[Clamp], time: float):
    """(points, triangles) of every clamp drawn at `time`, each face with its own corners (flat)."""
    faces = np.asarray(box((0, 0, 0), (1, 1, 1)).faces, dtype=np.int64)
    parts = []
    for clamp in items:
        corners = clamp.corners_at(time)
        if corners is not None:
            parts.append(corners[faces].reshape(-1, 3))
    return parts
