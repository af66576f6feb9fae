"""An [[objects]] table's shape as a tet mesh: `shape = "box"` by sim.model.mesh.box_bcc (unchanged,
so the slab goldens keep their bytes), every other shape and every `surface` file by isosurface
stuffing (sim.meshing.stuffing) in the shape's own frame, cached (app/build/mesh_cache.py), then placed at
the object's centre along its axis."""
from __future__ import annotations

import numpy as np

from fissure.app.errors import UserError
from fissure.sim.meshing import sdf, sdf_profiles
from fissure.sim.model.mesh import TetMesh, box_bcc, box_bcc_tet_count, face_connected_pieces, load_tet_mesh


def sdf_shape(obj, loops=None) -> sdf.Shape:
    """The sim.meshing.sdf shape of a shape object (an extrusion's loops from its outline, else as given)."""
    o = obj
    if o.shape == "box":
        return sdf.Box(tuple(o.size))
    if o.shape == "rounded_box":
        return sdf.RoundedBox(tuple(o.size), o.corner_radius)
    if o.shape == "sphere":
        return sdf.Sphere(o.radius)
    if o.shape == "cylinder":
        return sdf.Cylinder(o.radius, o.height)
    if o.shape == "tube":
        return sdf.Tube(o.radius, o.inner_radius, o.height)
    if o.shape == "disc":
        return sdf.Disc(o.radius, o.height, o.corner_radius)
    if o.shape == "column":
        return sdf_profiles.Column(o.radius, o.height, o.flutes, o.flute_radius)
    if o.shape == "ingot":
        return sdf_profiles.Ingot(tuple(o.bottom_size), tuple(o.top_size), o.height, o.corner_radius)
    if o.shape == "extrusion":
        return sdf_profiles.Extrusion(loops if loops is not None else (tuple(o.outline),), o.thickness)
    raise ValueError(f"no such shape {o.shape!r}")  # the scene loader allows only the above


def _extrusion_loops(obj, what: str):
    if obj.outline_image is None:
        return None
    from fissure.app.build.outline_image import silhouette_loops

    loops = silhouette_loops(obj.outline_image, obj.width, obj.axis, f"{what}.outline_image")
    problem = sdf_profiles.Extrusion(loops, obj.thickness).problems()
    if problem:
        raise UserError(f"{what}.outline_image: {obj.outline_image.name}: its silhouette's {problem[0][0]} {problem[0][1]}")
    return loops


def solid(obj, what: str):
    """(implicit for sim.meshing.stuffing, its frame in the world, what decides its mesh: the record for
    the cache key) of a shape or surface object."""
    from fissure.sim.meshing.stuffing import SDFImplicit

    if obj.surface is not None:
        from fissure.app.build.mesh_cache import file_digest
        from fissure.app.build.surface_file import read_surface
        from fissure.sim.meshing.surface import TriangleSurface

        V, F = read_surface(obj.surface, f"{what}.surface", obj.scale)
        return TriangleSurface(V, F), np.eye(3), {"surface": file_digest(obj.surface), "scale": obj.scale}
    shape = sdf_shape(obj, _extrusion_loops(obj, what))
    return SDFImplicit(shape), sdf.axis_frame(obj.axis or "y"), {"shape": repr(shape)}


def object_mesh(obj, seed: int, material: int, what: str) -> TetMesh:
    """The object's tets in the world (rest positions), all of material `material`."""
    if obj.mesh is not None:
        return load_tet_mesh(obj.mesh, scale=obj.scale, translate=obj.center, material=material)
    if obj.shape == "box":
        return box_bcc(obj.size, obj.center, obj.cell_size, obj.jitter, seed=seed, material=material)
    from fissure.app.build.mesh_cache import cached
    from fissure.sim.meshing.stuffing import placed, stuff

    implicit, frame, record = solid(obj, what)
    record.update(cell_size=obj.cell_size, jitter=obj.jitter, seed=seed)
    X, T = cached(record, lambda: stuff(implicit, obj.cell_size, obj.jitter, seed))
    X, T = placed(X, T, frame, obj.center)
    mesh = TetMesh(X, T.astype(np.int32), np.full(len(T), material, dtype=np.int32))
    pieces = face_connected_pieces(mesh.T)
    if pieces > 1:
        mesh.warnings.append(f"{what}: at cell_size {obj.cell_size:g} its tets make {pieces} separate pieces (parts "
                             "thinner than about a cell, or separate islands of the shape); a smaller cell_size "
                             "keeps a thin part whole")
    return mesh


def estimated_tets(obj, what: str = "object") -> int:
    """About how many tets a generated object makes, without meshing it (exact for boxes);
    a surface file is read for its volume and area."""
    from fissure.sim.meshing.stuffing import tets_estimate

    if obj.shape == "box":
        return box_bcc_tet_count(obj.size, obj.cell_size)
    if obj.surface is not None:
        from fissure.app.build.surface_file import read_surface
        from fissure.sim.meshing.surface import TriangleSurface

        s = TriangleSurface(*read_surface(obj.surface, f"{what}.surface", obj.scale))
        return tets_estimate(s.volume, s.area, obj.cell_size)
    if obj.shape == "extrusion" and obj.outline_image is not None:
        shape = sdf_shape(obj, _extrusion_loops(obj, what))
    else:
        shape = sdf_shape(obj)
    return tets_estimate(shape.volume, shape.area, obj.cell_size)
