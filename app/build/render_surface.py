"""Each object's own surface for the embedded render surface (sim.meshing.embedded): the closest
point of its shape (its SDF) or of its surface file, in the world at rest."""
from __future__ import annotations

import numpy as np

from fissure.sim.meshing.embedded import EmbeddedSurface, SolidSurface


def embedded_surface(spec, mesh) -> EmbeddedSurface | None:
    """The scene's embedded render surface over `mesh` (the merged mesh of app.build.inputs), or
    None when `[render] surface = "tets"`."""
    if spec.render.surface != "embedded" or mesh.object_nodes is None:
        return None
    material_ids = {name: i for i, name in enumerate(spec.materials)}
    solids = [SolidSurface(int(mesh.object_nodes[i]), int(mesh.object_nodes[i + 1]), float(obj.cell_size),
                           _closest(obj, f"objects[{i}]"), int(spec.render.subdivisions),
                           _material_at(obj, material_ids))
              for i, obj in enumerate(spec.objects)]
    return EmbeddedSurface(mesh.X, mesh.T, solids)


def _material_at(obj, material_ids: dict):
    """rest points -> the material of the object's regions there (None: one material)."""
    if not obj.regions:
        return None
    from fissure.app.build.inputs import object_regions
    from fissure.sim.model.regions import region_materials

    regions = object_regions(obj, material_ids)
    material = material_ids[obj.material]
    return lambda p: region_materials(p, material, regions)


def _closest(obj, what: str):
    """world points -> the closest points of the object's own surface (None: a tet mesh file or a
    box, whose faces are its surface)."""
    if obj.mesh is not None or (obj.shape == "box" and obj.surface is None):
        return None  # (sim.model.mesh.box_bcc keeps the box's faces exactly)
    from fissure.app.build.shapes import solid
    from fissure.sim.meshing import sdf

    implicit, frame, _ = solid(obj, what)
    shape = getattr(implicit, "shape", None)
    if shape is None:  # a surface file (sim.meshing.surface.TriangleSurface)
        return _moved(lambda p: implicit.closest(p, float(obj.cell_size)), frame, obj.center)
    step = 1e-4 * float(obj.cell_size)
    return _moved(lambda p: sdf.closest_on_surface(shape, p, step), frame, obj.center)


def _moved(local_closest, frame, center):
    """A closest-point function of the shape's own frame (x_world = x_local @ frame + center,
    sim.meshing.stuffing.placed; frame orthonormal) as one of the world."""
    frame = np.asarray(frame, dtype=np.float64)
    center = np.asarray(center, dtype=np.float64)
    return lambda p: local_closest((np.asarray(p) - center) @ frame.T) @ frame + center
