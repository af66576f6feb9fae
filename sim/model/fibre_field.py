"""Fibre fields: a unit fibre direction per tet (rest space) for the fibre energy term and the
direction-dependent edge strength.

    uniform          one direction everywhere (a slab's grain, a log's grain along its axis)
    radial           away from an axis, in the plane across it (a log's rays)
    circumferential  around an axis (a log's rings: axis x radial)
    mesh             the `fibre` cell data of a tet mesh file, one vector per tet
    image            directions painted in an image (2 rgb - 1, like a normal map), projected
                     onto the object as impurity images are (sim.model.impurity)

Fibre directions are lines, not arrows: a and -a are the same fibre (every use is even in a)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fissure.sim.errors import SimInputError

FIELDS = ("uniform", "radial", "circumferential", "mesh", "image")


def unit(v, what: str) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    norm = float(np.linalg.norm(v)) if np.all(np.isfinite(v)) else float("nan")
    if not norm > 1e-12:
        raise SimInputError(f"{what} = {v.tolist()}: must be a finite, nonzero vector")
    return v / norm


@dataclass(frozen=True)
class FibreField:
    kind: str
    direction: tuple = (1.0, 0.0, 0.0)  # uniform
    origin: tuple = (0.0, 0.0, 0.0)  # radial / circumferential: a point on the axis
    axis: tuple = (0.0, 1.0, 0.0)  # radial / circumferential
    image: np.ndarray | None = None  # image: [H, W, 3] directions
    projection: object = None  # image: a sim.model.impurity.Projection

    def __post_init__(self):
        if self.kind not in FIELDS:
            raise SimInputError(f"fibre field {self.kind!r}: expected one of {', '.join(FIELDS)}")
        unit(self.direction, "fibre direction")
        if self.kind in ("radial", "circumferential"):
            unit(self.axis, "fibre axis")
        if self.kind == "image" and (self.image is None or self.projection is None):
            raise SimInputError("fibre field \"image\" needs an image and a projection")
        if not np.all(np.isfinite(self.origin)):
            raise SimInputError(f"fibre origin = {list(self.origin)}: must be finite")


def _perpendicular(u: np.ndarray) -> np.ndarray:
    """A fixed unit vector across u (for points on the axis, where radial is undefined)."""
    helper = np.eye(3)[int(np.argmin(np.abs(u)))]
    p = np.cross(u, helper)
    return p / np.linalg.norm(p)


def fibre_directions(field: FibreField, points: np.ndarray, cell_fibre: np.ndarray | None = None,
                     source: str = "mesh") -> np.ndarray:
    """Unit fibre directions [k, 3] at the given rest points (tet centroids), or from the mesh
    file's per-tet `fibre` vectors (`cell_fibre`, for kind "mesh")."""
    points = np.asarray(points, dtype=np.float64)
    if field.kind == "uniform":
        return np.tile(unit(field.direction, "fibre direction"), (len(points), 1))
    if field.kind == "image":
        v = field.projection.sample(field.image, points)
        norm = np.linalg.norm(v, axis=1)
        bad = ~(norm > 1e-6)
        if bad.any():
            raise SimInputError(f"{source}: the fibre image gives no direction (a mid-grey 0.5, 0.5, 0.5 pixel) at "
                                f"{int(bad.sum())} tets, the first at {np.round(points[np.argmax(bad)], 4).tolist()}")
        return v / norm[:, None]
    if field.kind == "mesh":
        if cell_fibre is None:
            raise SimInputError(f"{source}: fibre field \"mesh\" needs a `fibre` cell-data vector per tet in the file")
        v = np.asarray(cell_fibre, dtype=np.float64)
        norm = np.linalg.norm(v, axis=1)
        bad = ~(np.isfinite(norm) & (norm > 1e-12))
        if bad.any():
            t = int(np.argmax(bad))
            raise SimInputError(f"{source}: fibre cell data of tet {t} is {v[t].tolist()}: must be a finite, nonzero vector")
        return v / norm[:, None]
    u = unit(field.axis, "fibre axis")
    rel = points - np.asarray(field.origin, dtype=np.float64)
    radial = rel - np.outer(rel @ u, u)
    r = np.linalg.norm(radial, axis=1)
    on_axis = r <= 1e-9 * max(1.0, float(np.abs(rel).max(initial=0.0)))
    radial = np.where(on_axis[:, None], _perpendicular(u), radial / np.where(on_axis, 1.0, r)[:, None])
    if field.kind == "radial":
        return radial
    return np.cross(u, radial)
