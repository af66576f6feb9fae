"""Reading [[objects]] tables and the tables nested in them (fibre, regions, impurity layers), and
the files they name (meshes, surfaces, images): app/scene/load.py reads the rest of the file."""
from __future__ import annotations

import dataclasses
from pathlib import Path

from fissure.app.paths import unusable_name
from fissure.app.scene.objects import (
    MESH_SUFFIXES,
    OBJECT_TABLES,
    SURFACE_SUFFIXES,
    FibreSpec,
    ImpuritySpec,
    ObjectSpec,
    RegionSpec,
)
from fissure.app.scene.reader import Reader, join
from fissure.app.scene.shapes import check_dimensions, check_extrusion, check_jitter, fill_defaults, reject_foreign_keys
from fissure.sim.keys import ABSENT, file_keys, format_value, suggest


def read_object(r: Reader, table: dict, i: int, materials, base_dir: Path) -> ObjectSpec:
    path = join("objects", i)
    values = r.fields(ObjectSpec, table, path, nested=OBJECT_TABLES, name=f"object{i}")
    if values["material"] not in materials:
        r.fail(join(path, "material"), f"no such material ({suggest(values['material'], materials, have='have')})",
               values["material"])
    values["regions"] = _regions(r, table, path, materials)
    values["impurity"] = _impurities(r, table, path, base_dir)
    used = [materials[values["material"]]] + [materials[reg.material] for reg in values["regions"]]
    values["fibre"] = _fibre(r, table, path, used, generated="mesh" not in table, base_dir=base_dir)
    given = [k for k in ("shape", "mesh", "surface") if k in table]
    if len(given) > 1:
        r.fail(join(path, given[1]), f"not with {join(path, given[0])} (give exactly one of shape / mesh / surface)",
               table[given[1]])
    if values["mesh"]:
        r.only_for(table, ("size", "cell_size", "jitter", *ObjectSpec.SHAPE_KEYS), path,
                   "generated shapes (this object has a mesh)")
        values.update(shape="", mesh=_mesh_file(r, values["mesh"], join(path, "mesh"), base_dir))
    elif values["surface"]:
        r.only_for(table, ObjectSpec.SHAPE_KEYS, path, "built-in shapes (this object is a surface)")
        values.update(shape="", surface=_surface_file(r, values["surface"], join(path, "surface"), base_dir))
    else:
        r.only_for(table, ("scale",), path, f"mesh and surface objects (this one is shape = {format_value(values['shape'])})")
        values.update(mesh=None, surface=None)
        reject_foreign_keys(r, table, path, values["shape"])
        fill_defaults(values)
        if values["shape"] == "extrusion":
            check_extrusion(r, table, values, path)
            if values["outline_image"] is not None:
                values["outline_image"] = _image_file(r, values["outline_image"], join(path, "outline_image"),
                                                      base_dir)
    obj = ObjectSpec(**values)
    check_jitter(r, table, obj, path)
    if obj.shape:
        check_dimensions(r, table, obj, path)
    return obj


def _regions(r: Reader, table: dict, path: str, materials) -> tuple[RegionSpec, ...]:
    raw = table.get("regions", [])
    rpath = join(path, "regions")
    if not isinstance(raw, list) or not all(isinstance(t, dict) for t in raw):
        r.fail(rpath, "expected an array of tables ([[objects.regions]])", raw)
    regions = []
    for i, t in enumerate(raw):
        here = join(rpath, i)
        spec = RegionSpec(**r.fields(RegionSpec, t, here))
        if spec.material not in materials:
            r.fail(join(here, "material"), f"no such material ({suggest(spec.material, materials, have='have')})",
                   spec.material)
        for k in ("size", "radius", "axis", "height"):
            if k in t and k not in RegionSpec.KEYS_OF[spec.shape]:
                users = " or ".join(format_value(s) for s, keys in RegionSpec.KEYS_OF.items() if k in keys)
                r.fail(join(here, k), f"only for shape = {users} (this region is shape = {format_value(spec.shape)})",
                       t[k])
        regions.append(spec)
    return tuple(regions)


def check_bounds(r: Reader, raw: dict, values: dict, path: str) -> None:
    lo, hi = values["bounds_min"], values["bounds_max"]
    if (lo is None) != (hi is None):
        given = "bounds_min" if lo is not None else "bounds_max"
        r.fail(join(path, given), "needs bounds_min and bounds_max together", raw[given])
    if lo is not None and not all(a < b for a, b in zip(lo, hi)):
        r.fail(join(path, "bounds_max"), f"must be > {join(path, 'bounds_min')} = {format_value(lo)} in every "
               "component", hi)


def _image_file(r: Reader, text: str, path: str, base_dir: Path) -> Path:
    file = base_dir / text
    why = unusable_name(file)
    if why:
        r.fail(path, f"not a usable file name ({why})", text)
    file = file.resolve()
    if file.is_dir():
        r.fail(path, f"is a folder ({file}), expected an image file", text)
    if not file.is_file():
        r.fail(path, f"no such image file ({file})", text)
    return file


AXIS_PROJECTIONS = ("planar", "cylindrical", "volume")


def _impurities(r: Reader, table: dict, path: str, base_dir: Path) -> tuple[ImpuritySpec, ...]:
    raw = table.get("impurity", [])
    ipath = join(path, "impurity")
    if isinstance(raw, dict):
        raw = [raw]
    if not isinstance(raw, list) or not all(isinstance(t, dict) for t in raw):
        r.fail(ipath, "expected an array of tables ([[objects.impurity]])", raw)
    layers = []
    for i, t in enumerate(raw):
        here = join(ipath, i)
        values = r.fields(ImpuritySpec, t, here)
        sources = [k for k in ("image", "slices", "procedural") if values[k] is not None]
        if len(sources) != 1:
            r.fail(here, "give exactly one of image, slices, procedural"
                   + (f" (it has {', '.join(sources)})" if sources else ""))
        source = sources[0] if sources[0] != "procedural" else values["procedural"]
        allowed = ImpuritySpec.KEYS_OF[source] + ImpuritySpec.SHARED
        for k in t:
            if k in file_keys(ImpuritySpec) and k not in allowed:
                users = [s for s, keys in ImpuritySpec.KEYS_OF.items() if k in keys]
                whom = " or ".join(f'procedural = "{s}"' if s in ("gaussian_band", "noise") else s for s in users)
                r.fail(join(here, k), f"only for {whom} layers (this one is {'procedural = ' + format_value(source) if source in ('gaussian_band', 'noise') else source})", t[k])
        if source in ("image", "slices"):
            if (values["projection"] == "volume") != (source == "slices"):
                r.fail(join(here, "projection"), "volume goes with slices (a stack of images), and slices with "
                       "projection = \"volume\"", values["projection"])
            if "axis" in t and values["projection"] not in AXIS_PROJECTIONS:
                r.fail(join(here, "axis"), f"only for projection = {' or '.join(map(format_value, AXIS_PROJECTIONS))} "
                       f"(this one is {format_value(values['projection'])})", t["axis"])
            check_bounds(r, t, values, here)
        if source == "image":
            values["image"] = _image_file(r, values["image"], join(here, "image"), base_dir)
        if values["strength_scale"] == 1.0 and values["stiffness_scale"] == 1.0:
            r.fail(here, "does nothing: give strength_scale or stiffness_scale (the factors where the impurity is 1)")
        layers.append(ImpuritySpec(**values))
    return tuple(layers)


def _fibre(r: Reader, table: dict, path: str, used: list, generated: bool, base_dir: Path) -> FibreSpec | None:
    """The object's fibre table, checked against the materials it is made of (fibres need a
    material with fibre_stiffness > 0 or strength_across, and such a material needs fibres) and
    its kind of mesh."""
    fpath = join(path, "fibre")
    raw = table.get("fibre")
    fibrous = [m for m in used if m.needs_fibres]
    material = fibrous[0] if fibrous else used[0]
    if raw is None:
        if material.needs_fibres:
            why = (f"fibre_stiffness = {format_value(material.fibre_stiffness)}" if material.fibre_stiffness > 0
                   else f"strength_across = {format_value(material.strength_across)}")
            r.fail(path, f"needs a fibre table: its material '{material.name}' has {why} "
                   f"(e.g. fibre = {{ field = \"uniform\", direction = [1, 0, 0] }})")
        return None
    if not isinstance(raw, dict):
        r.fail(fpath, "expected a table, e.g. { field = \"uniform\", direction = [1, 0, 0] }", raw)
    spec = FibreSpec(**r.fields(FibreSpec, raw, fpath))
    for k in ("direction", "origin", "axis", "image", "projection", "bounds_min", "bounds_max"):
        if k in raw and k not in FibreSpec.KEYS_OF[spec.field]:
            users = " or ".join(format_value(f) for f, keys in FibreSpec.KEYS_OF.items() if k in keys)
            r.fail(join(fpath, k), f"only for field = {users} (this one is field = {format_value(spec.field)})", raw[k])
    if not material.needs_fibres:
        whose = (f"its material '{material.name}' has neither fibre_stiffness > 0 nor strength_across" if len(used) == 1
                 else "none of its materials has fibre_stiffness > 0 or strength_across")
        r.fail(fpath, f"{whose}, so there are no fibres to orient (give the material fibre_stiffness > 0 or "
               "strength_across, or drop the table)", ABSENT)
    if spec.field == "mesh" and generated:
        r.fail(join(fpath, "field"), "only for objects read from a mesh file (this one is a generated shape)",
               spec.field)
    if spec.field == "image":
        if spec.image is None:
            r.fail(join(fpath, "image"), "missing (expected the path of an image whose colours are directions)")
        if "axis" in raw and spec.projection not in AXIS_PROJECTIONS:
            r.fail(join(fpath, "axis"), f"only for projection = \"planar\" or \"cylindrical\" (this one is "
                   f"{format_value(spec.projection)})", raw["axis"])
        check_bounds(r, raw, {"bounds_min": spec.bounds_min, "bounds_max": spec.bounds_max}, fpath)
        spec = dataclasses.replace(spec, image=_image_file(r, spec.image, join(fpath, "image"), base_dir))
    return spec


def _mesh_file(r: Reader, text: str, path: str, base_dir: Path) -> Path:
    return _input_file(r, text, path, base_dir, MESH_SUFFIXES, "tet mesh file")


def _surface_file(r: Reader, text: str, path: str, base_dir: Path) -> Path:
    return _input_file(r, text, path, base_dir, SURFACE_SUFFIXES, "surface file")


def _input_file(r: Reader, text: str, path: str, base_dir: Path, suffixes, what: str) -> Path:
    file = (base_dir / text).resolve()
    if file.suffix.lower() not in suffixes:
        r.fail(path, f"expected a {', '.join(suffixes)} {what}", text)
    if file.is_dir():
        r.fail(path, f"is a folder ({file}), expected a {what}", text)
    if not file.is_file():
        r.fail(path, f"no such file ({file})", text)
    return file


