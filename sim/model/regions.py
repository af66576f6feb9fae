"""Regions of other materials inside an object: a tet takes the material of the last region that
contains its rest centroid, else its object's (host, numpy)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fissure.sim.errors import SimInputError

SHAPES = ("box", "sphere", "cylinder")


@dataclass(frozen=True)
class Region:
    material: int  # material id
    shape: str  # box | sphere | cylinder
    center: tuple = (0.0, 0.0, 0.0)  # absolute (rest space)
    size: tuple = (1.0, 1.0, 1.0)  # box extents
    radius: float = 0.5  # sphere, cylinder
    axis: tuple = (0.0, 1.0, 0.0)  # cylinder axis
    height: float = float("inf")  # cylinder length along its axis (centred on center)

    def __post_init__(self):
        if self.shape not in SHAPES:
            raise SimInputError(f"region shape {self.shape!r}: expected one of {', '.join(SHAPES)}")
        if not (np.all(np.asarray(self.size) > 0) and self.radius > 0 and self.height > 0):
            raise SimInputError(f"region {self}: size, radius and height must be positive")
        if not np.linalg.norm(self.axis) > 0:
            raise SimInputError(f"region axis {list(self.axis)}: must be nonzero")

    def contains(self, points: np.ndarray) -> np.ndarray:
        rel = np.asarray(points, dtype=np.float64) - np.asarray(self.center, dtype=np.float64)
        if self.shape == "box":
            return np.all(np.abs(rel) <= 0.5 * np.asarray(self.size), axis=1)
        if self.shape == "sphere":
            return np.einsum("ij,ij->i", rel, rel) <= self.radius**2
        u = np.asarray(self.axis, dtype=np.float64) / np.linalg.norm(self.axis)
        along = rel @ u
        across = rel - np.outer(along, u)
        return (np.einsum("ij,ij->i", across, across) <= self.radius**2) & (np.abs(along) <= 0.5 * self.height)


def region_materials(centroids: np.ndarray, material: int, regions) -> np.ndarray:
    """Material id per tet: the last containing region's, else `material`."""
    ids = np.full(len(centroids), material, dtype=np.int32)
    for region in regions:
        ids[region.contains(centroids)] = region.material
    return ids
