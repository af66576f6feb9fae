"""Scene spec -> simulation inputs: the merged tet mesh, materials, constraints, solver settings."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fissure.app.build.images import channel_values, direction_pixels, read_image, read_volume
from fissure.app.errors import UserError
from fissure.sim.errors import MeshError, SimInputError
from fissure.sim.fracture.settings import FractureSettings
from fissure.sim.model.fibre_field import FibreField, fibre_directions
from fissure.sim.model.impurity import Binding, Layer, Projection, axis_vector
from fissure.sim.model.material import Material
from fissure.sim.model.mesh import TetMesh, merge
from fissure.sim.model.regions import Region, region_materials
from fissure.sim.solver.settings import SolverSettings

# sim.world (Taichi) is imported by build_inputs only, so that build_mesh (and `fissure check`, which
# meshes the scene) never loads Taichi


@dataclass
class SimInputs:
    mesh: TetMesh
    materials: list[Material]
    constraints: list  # sim.model.constraints.Constraint
    solver: SolverSettings
    fracture: FractureSettings
    initial_velocity: np.ndarray
    terms: dict  # registry name -> settings of the node and stencil terms (sim.terms.registry)


def build_mesh(spec) -> tuple[TetMesh, np.ndarray]:
    """All objects of the scene as one mesh (material id = the material's position in the file),
    plus each node's initial velocity."""
    parts = build_parts(spec)
    densities = np.array([m.density for m in spec.materials.values()], dtype=np.float64)
    velocities = [initial_velocities(part, obj.initial_velocity, obj.initial_angular_velocity, densities)
                  for obj, part in zip(spec.objects, parts)]
    return merge(parts), np.concatenate(velocities)


def initial_velocities(part: TetMesh, velocity, angular_velocity, densities: np.ndarray) -> np.ndarray:
    """[n, 3] v = v0 + w x (X - c) at the part's nodes, c its centre of mass at rest (its tets'
    centroids weighted by density times volume: the lumped masses' centre too)."""
    X = part.X
    v = np.tile(np.asarray(velocity, dtype=np.float64), (len(X), 1))
    w = np.asarray(angular_velocity, dtype=np.float64)
    if not w.any():
        return v
    mass = densities[part.tet_material] * part.volumes()
    centre = (X[part.T].mean(axis=1) * mass[:, None]).sum(axis=0) / mass.sum()
    return v + np.cross(w, X - centre)


def build_parts(spec) -> list[TetMesh]:
    """Each object's mesh, with its materials, fibres and impurity layers."""
    from fissure.app.build.shapes import object_mesh

    material_ids = {name: i for i, name in enumerate(spec.materials)}
    parts = []
    for i, obj in enumerate(spec.objects):
        mid = material_ids[obj.material]
        try:
            part = object_mesh(obj, spec.seed + 1009 * i, mid, f"objects[{i}]")
            if obj.regions:
                part.tet_material = _regions(obj, part, material_ids, i)
            if obj.fibre is not None:
                part.tet_fibre = _fibres(obj, part, i)
            part.impurity = _impurity(obj, part, i, spec.seed + 1009 * i, spec.source.parent)
        except (MeshError, SimInputError) as err:
            raise UserError(f"objects[{i}] ({obj.name}): {err}") from None
        _measure_thinnest(part, obj, f"objects[{i}] ({obj.name})", spec.presets)
        parts.append(part)
    if (parts and spec.solver.integrator == "newmark" and spec.fracture.enabled
            and spec.solver.newmark_gamma < NEWMARK_FRACTURE_GAMMA):
        parts[0].warnings.append(NEWMARK_FRACTURE_WARNING)
    return parts


# docs/physics.md#time-stepping: every built-in quick preset runs through its fracture at 0.7; at
# 0.5 the quick slab, the steak and the column blow up
NEWMARK_FRACTURE_GAMMA = 0.7
NEWMARK_FRACTURE_WARNING = ('solver.integrator = "newmark" with newmark_gamma below 0.7 is not robust through '
                            'fracture: a tear such as the quick slab\'s can blow up; newmark_gamma = 0.7 damps the '
                            'highest frequencies enough (docs/physics.md#time-stepping)')


def _measure_thinnest(part: TetMesh, obj, what: str, presets: dict) -> None:
    """The object's thinnest part in cells (its cell_size; a mesh file's mean edge length), and a
    warning below LOCKING_CELLS (docs/physics.md#locking) that names a preset whose cells are
    enough."""
    from fissure.sim.model.quality import edge_lengths
    from fissure.sim.model.thickness import LOCKING_CELLS, thinnest_part

    cell = obj.cell_size if obj.generated else float(edge_lengths(part.X, part.T).mean())
    part.thinnest = thin = thinnest_part(part.X, part.T, cell)
    if thin.cells < LOCKING_CELLS:
        at = ", ".join(f"{v:.3g}" for v in thin.where)
        enough = [(p.name, thin.thickness / p.cell_size) for p in presets.values()
                  if obj.generated and p.cell_size is not None and thin.thickness / p.cell_size >= LOCKING_CELLS]
        cure = (f"its {enough[0][0]} preset has about {enough[0][1]:.0f}" if enough
                else "a smaller cell_size bends as it should")
        part.warnings.append(
            f"{what}: {thin.cells:.1f} cells through its thinnest part ({thin.thickness:.3g} m, at ({at})); "
            f"linear tets bend too stiffly with fewer than {LOCKING_CELLS:g} (a beam of 2 cells about 23 % too "
            f"stiff, of 4 about 6 %: docs/physics.md#locking); {cure}")


def object_regions(obj, material_ids: dict) -> list[Region]:
    """The object's [[objects.regions]] in the world."""
    return [Region(material_ids[reg.material], reg.shape, center=tuple(np.add(obj.center, reg.center)),
                   size=tuple(reg.size), radius=reg.radius, axis=tuple(reg.axis), height=reg.height)
            for reg in obj.regions]


def _regions(obj, part: TetMesh, material_ids: dict, i: int) -> np.ndarray:
    centroids = part.centroids()
    regions = object_regions(obj, material_ids)
    for j, (reg, region) in enumerate(zip(obj.regions, regions)):
        if not region.contains(centroids).any():
            raise UserError(f"objects[{i}] ({obj.name}): regions[{j}] ({reg.shape} of {reg.material}) contains no tet "
                            f"of the object (its center is relative to the object's center {list(obj.center)})")
    return region_materials(centroids, int(part.tet_material[0]), regions)


def _projection(obj, part: TetMesh, kind: str, axis, bounds_min, bounds_max) -> Projection:
    """A projection over the given bounds (relative to the object's center), else the object's
    bounding box."""
    if bounds_min is None:
        lo, hi = part.X.min(axis=0), part.X.max(axis=0)
    else:
        lo, hi = np.add(obj.center, bounds_min), np.add(obj.center, bounds_max)
    return Projection(kind, axis if isinstance(axis, str) else tuple(axis), tuple(lo), tuple(hi))


def _fibres(obj, part: TetMesh, i: int) -> np.ndarray:
    f = obj.fibre
    origin = tuple(np.add(obj.center, f.origin))
    image = projection = None
    if f.field == "image":
        what = f"objects[{i}].fibre.image"
        image = direction_pixels(read_image(f.image, what), what, f.image)
        projection = _projection(obj, part, f.projection, f.axis, f.bounds_min, f.bounds_max)
    axis = tuple(axis_vector(f.axis))
    field = FibreField(f.field, direction=tuple(f.direction), origin=origin, axis=axis, image=image,
                       projection=projection)
    return fibre_directions(field, part.centroids(), part.cell_fibre, source=str(obj.mesh or f.image or obj.name))


def _impurity(obj, part: TetMesh, i: int, seed: int, base_dir) -> list[Binding]:
    """The object's impurity layers, each over all of its tets."""
    bindings = []
    for j, layer in enumerate(obj.impurity):
        what = f"objects[{i}].impurity[{j}].{layer.source if layer.source in ('image', 'slices') else 'procedural'}"
        image = projection = None
        if layer.source == "image":
            image = channel_values(read_image(layer.image, what), layer.channel, layer.invert, layer.gamma, what,
                                   layer.image)
        elif layer.source == "slices":
            image = read_volume(layer.slices, base_dir, layer.channel, layer.invert, layer.gamma, what)
        if image is not None:
            projection = _projection(obj, part, layer.projection, layer.axis, layer.bounds_min, layer.bounds_max)
        axis = layer.axis if isinstance(layer.axis, str) else tuple(layer.axis)
        sim_layer = Layer(strength_scale=layer.strength_scale, stiffness_scale=layer.stiffness_scale, image=image,
                          projection=projection, procedural=layer.procedural or "",
                          center=tuple(np.add(obj.center, layer.center)), axis=axis, width=layer.width,
                          scale=layer.scale, octaves=layer.octaves, seed=seed + layer.seed_offset)
        bindings.append(Binding(np.arange(part.n_tets), sim_layer))
    return bindings


def build_inputs(spec) -> SimInputs:
    """The scene's simulation inputs: its settings and constraints are the simulation's own
    (sim.keys), so only the mesh is built here (and each constraint checked to hold a node)."""
    mesh, v0 = build_mesh(spec)
    for i, c in enumerate(spec.constraints):
        inside = np.all((mesh.X >= c.region_min) & (mesh.X <= c.region_max), axis=1)
        if not inside.any():
            raise UserError(f"{spec.source.name}: constraints[{i}] ({c.name}): region {list(c.region_min)} .. "
                            f"{list(c.region_max)} contains no mesh node")
    if spec.terms.get("loads"):
        from fissure.sim.terms.load_spec import nodal_forces

        try:
            nodal_forces(mesh.X, mesh.T, spec.terms["loads"])
        except SimInputError as err:
            raise UserError(f"{spec.source.name}: {err}") from None
    materials = [m.physics() for m in spec.materials.values()]
    return SimInputs(mesh, materials, list(spec.constraints), spec.solver, spec.fracture, v0, dict(spec.terms))


def build_world(spec, inputs: SimInputs, materials: list[Material] | None = None):
    """The scene's World as `fissure run` steps it (the materials may be replaced, for studies)."""
    from fissure.sim.world import World

    return World(inputs.mesh, inputs.materials if materials is None else materials, inputs.constraints,
                 inputs.solver, inputs.fracture, seed=spec.seed, initial_velocity=inputs.initial_velocity,
                 terms=inputs.terms)
