"""The constraints' held ends drawn as clamps (`[render] clamps`), so that a solid held by a
constraint is seen held by something: each constraint's held nodes of each object, at rest, boxed,
the box standing out of the object by a jaw's thickness wherever the held part reaches the object's
outside (so that it grips the end, not the middle), and carried as the constraint carries its
nodes (a kinematic constraint's motion, exactly; a released one is no longer drawn). With
`clamp_style = "hand"` a hand grips the held part's free end instead (app.run.hands). They are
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
    hand: tuple | None = None  # (points, triangles) at rest of the hand drawn instead of the box

    def corners_at(self, time: float) -> np.ndarray | None:
        """The box's 8 corners (render.primitives.box's order) at `time`; None once released."""
        return self._moved(box(self.lo, self.hi).positions, time)

    def _moved(self, points: np.ndarray, time: float) -> np.ndarray | None:
        c = self.constraint
        if c.type == "kinematic" and time > c.until:
            return None
        return c.moved(points, time)

    def part_at(self, time: float) -> tuple[np.ndarray, np.ndarray] | None:
        """(points, triangles) drawn at `time`: the hand with shared corners (shaded smooth), the
        box with each face's own (flat); None once released."""
        if self.hand is not None:
            points = self._moved(self.hand[0], time)
            return None if points is None else (points, self.hand[1])
        corners = self.corners_at(time)
        if corners is None:
            return None
        faces = np.asarray(box((0, 0, 0), (1, 1, 1)).faces, dtype=np.int64)
        return corners[faces].reshape(-1, 3), np.arange(3 * len(faces)).reshape(-1, 3)


def clamps(constraints, mesh, style: str = "box") -> list[Clamp]:
    """A clamp per constraint and object it holds nodes of (mesh: the merged mesh as built);
    `style` "hand": a hand where the held part has a free end (app.run.hands), else the box."""
    from fissure.app.run.hands import hand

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
            drawn = hand(held, lo_obj, hi_obj) if style == "hand" else None
            out.append(Clamp(c, np.where(lo <= lo_obj + tol, lo - jaw, lo), np.where(hi >= hi_obj - tol, hi + jaw, hi),
                             drawn))
    return out


def clamp_parts(items: list[Clamp], time: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """(points, triangles) of every clamp drawn at `time` (Clamp.part_at)."""
    return [part for part in (clamp.part_at(time) for clamp in items) if part is not None]
