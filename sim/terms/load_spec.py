"""External loads as a scene declares them (`[[loads]]` tables) and the nodal forces they put on
a mesh at rest (host, numpy: no Taichi, so that a scene can be checked without compiling
anything). The term that applies them in the solve is sim.terms.loads."""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from fissure.sim.errors import SimInputError
from fissure.sim.keys import Choice, KeyProblem, Real, Text, Vector, format_value, key
from fissure.sim.model.mesh import outer_faces

TYPES = ("traction", "point")
MAX_LOADS = 16
_VEC3 = Vector(3, Real())


@dataclass(frozen=True)
class Load:
    """[[loads]]: a dead load, constant from t = 0, fixed in direction and size (it does not turn
    with the body): a traction (Pa) on the boundary faces whose corners lie in a region at rest,
    or a force (N) at the mesh node nearest a point at rest."""

    MAX_ITEMS: ClassVar[int] = MAX_LOADS  # [[loads]] tables a scene may have

    type: str = key(rule=Choice(TYPES), aliases=("kind",),
                    doc="traction: `traction` (Pa, per unit rest area) on every boundary face inside the region, "
                        "shared by its three corners; point: `force` (N) on the node nearest `at`")
    traction: tuple = key((0.0, 0.0, 0.0), _VEC3, ("pressure_vector", "stress"),
                          doc="traction only: force per unit rest area (Pa)",
                          default_text='**required** for `type = "traction"`')
    region_min: tuple = key((0.0, 0.0, 0.0), _VEC3, ("min", "box_min", "lower"),
                            doc="traction only: lower corner of the region (m) the loaded faces lie in, at rest",
                            default_text='**required** for `type = "traction"`')
    region_max: tuple = key((0.0, 0.0, 0.0), _VEC3, ("max", "box_max", "upper"),
                            doc="traction only: upper corner of the region (m)",
                            default_text='**required** for `type = "traction"`',
                            range_text="> `region_min` in every component")
    force: tuple = key((0.0, 0.0, 0.0), _VEC3, ("f",), doc="point only: the force (N)",
                       default_text='**required** for `type = "point"`')
    at: tuple = key((0.0, 0.0, 0.0), _VEC3, ("point", "position"),
                    doc="point only: where (m, at rest); the force goes to the mesh node nearest it",
                    default_text='**required** for `type = "point"`')
    name: str = key("", Text(nonempty=True), doc="name in messages", default_text='`"load<i>"`',
                    range_text="non-empty, unique")

    def check_keys(self, given) -> None:
        """Each type takes its own keys only; a traction's region is not empty."""
        own = {"traction": ("traction", "region_min", "region_max"), "point": ("force", "at")}[self.type]
        other = {"traction": ("force", "at"), "point": ("traction", "region_min", "region_max")}[self.type]
        for name in own:
            if name not in given:
                raise KeyProblem(name, f'is required for type = "{self.type}"')
        for name in other:
            if name in given:
                raise KeyProblem(name, f'only for type = "{"point" if self.type == "traction" else "traction"}" '
                                 f'(this load is "{self.type}")', given[name])
        if self.type == "traction" and not all(a < b for a, b in zip(self.region_min, self.region_max)):
            raise KeyProblem("region_max", f"must be > {{table}}.region_min = {format_value(self.region_min)} in every "
                             "component", self.region_max)


def nodal_forces(X: np.ndarray, T: np.ndarray, loads) -> np.ndarray:
    """[n, 3] the loads' forces on the nodes of a mesh at rest: a traction's on a face is its
    traction times the face's area, a third to each corner (the consistent load of a linear
    triangle under a uniform traction); a point load's goes to one node. Raises SimInputError
    naming a traction whose region holds no boundary face."""
    forces = np.zeros((len(X), 3))
    faces = outer_faces(np.asarray(T, dtype=np.int64)) if any(load.type == "traction" for load in loads) else None
    for i, load in enumerate(loads):
        name = load.name or f"load{i}"
        if load.type == "point":
            node = int(np.argmin(np.linalg.norm(X - np.asarray(load.at), axis=1)))
            forces[node] += load.force
            continue
        corners = X[faces]
        inside = np.all((corners >= np.asarray(load.region_min)) & (corners <= np.asarray(load.region_max)), axis=(1, 2))
        if not inside.any():
            raise SimInputError(f"loads[{i}] ({name}): region {list(load.region_min)} .. {list(load.region_max)} "
                                "contains no boundary face of the mesh")
        P = corners[inside]
        area = 0.5 * np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
        share = np.outer(area / 3.0, np.asarray(load.traction, dtype=np.float64))
        for k in range(3):
            np.add.at(forces, faces[inside][:, k], share)
    return forces
