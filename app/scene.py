"""Scene files: TOML -> validated, frozen SceneSpec. Every problem is one UserError line,
`<file>: <key path> = <value>: <what was expected>`; unknown tables and keys are errors with a
did-you-mean. The dataclasses (with each key's rule) are in app/scene_specs.py, the rules in
sim/keys.py; this module walks the file's tables and checks what spans several keys."""
from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import MISSING
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from app.errors import UserError
from app.paths import scenes_dir
from sim.keys import Invalid, format_value, suggest
from app.scene_shapes import check_dimensions, check_extrusion, check_jitter, fill_defaults, reject_foreign_keys
from app.scene_specs import (
    LOOK_KINDS, MESH_SUFFIXES, OBJECT_TABLES, SURFACE_SUFFIXES, CameraSpec, ConstraintSpec,
    FibreSpec, LightSpec, ImpuritySpec, LookSpec, MaterialSpec, MeasureSpec, ObjectSpec, PresetSpec,
    RegionSpec, RenderSpec, SceneSpec, file_keys,
    parse_res,
)
from sim.fracture.settings import FractureSettings
from sim.keys import ABSENT, KeyProblem
from sim.solver.settings import SolverSettings
from sim.terms import registry

__all__ = [
    "CameraSpec", "ConstraintSpec", "LightSpec", "MaterialSpec", "ObjectSpec", "PresetSpec", "RenderSpec",
    "SceneSpec", "builtin_scenes", "load_scene", "parse_res", "resolve_scene_path",
]

# Optional tables read field by field; their dataclasses need nothing but their own keys.
PLAIN_TABLES = {
    "solver": SolverSettings, "fracture": FractureSettings,
    "camera": CameraSpec, "light": LightSpec, "render": RenderSpec, "measure": MeasureSpec,
}
# the terms' tables (sim.terms.registry), a [[table]] for a term of many items
TERM_TABLES = {e.table: e for e in registry.TERMS if e.table}
# Every table of a scene file, as docs/scenes.md heads it, and the dataclass holding its keys.
SECTIONS = {
    "scene": SceneSpec, "materials.NAME": MaterialSpec, "materials.NAME.look": LookSpec, "[objects]": ObjectSpec, "objects.fibre": FibreSpec,
    "[objects.regions]": RegionSpec, "[objects.impurity]": ImpuritySpec, "[constraints]": ConstraintSpec,
    **{(f"[{t}]" if e.many else t): e.settings for t, e in TERM_TABLES.items()}, **PLAIN_TABLES,
    "presets.NAME": PresetSpec,
}
TOP_LEVEL = tuple(dict.fromkeys(name.strip("[]").split(".")[0] for name in SECTIONS))
_ABSENT = ABSENT  # a problem with no value to show
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _join(path: str, key) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    key = key if _BARE_KEY.fullmatch(key) else format_value(key)
    return f"{path}.{key}" if path else key


def _is_table_like(value) -> bool:
    return isinstance(value, dict) or (isinstance(value, list) and bool(value)
                                       and all(isinstance(v, dict) for v in value))


class Reader:
    """Reads one file's tables; knows the file's label so every message starts with it."""

    def __init__(self, label: str):
        self.label = label

    def fail(self, path: str, problem: str, value=_ABSENT):
        shown = "" if value is _ABSENT else f" = {format_value(value)}"
        raise UserError(f"{self.label}: {path}{shown}: {problem}")

    def check(self, rule, value, path: str):
        try:
            return rule.check(value)
        except Invalid as bad:
            if bad.index is not None:
                self.fail(_join(path, bad.index), bad.problem, bad.value)
            self.fail(path, bad.problem, value)

    def reject_unknown(self, table: dict, path: str, allowed, aliases=None) -> None:
        for name, value in table.items():
            if name not in allowed:
                kind = "table" if _is_table_like(value) else "key"
                hint = suggest(name, allowed, aliases)
                self.fail(_join(path, name), f"unknown {kind} ({hint})",
                          _ABSENT if kind == "table" else value)

    def table(self, raw: dict, name: str) -> dict:
        """An optional top-level [name] table ({} when absent)."""
        value = raw.get(name, {})
        if not isinstance(value, dict):
            self.fail(name, "expected a table", value)
        return value

    def fields(self, cls, table: dict, path: str, nested: dict | None = None, **defaults) -> dict:
        """The values of `cls`'s file keys from `table`: checked, or defaulted when absent.
        `nested` names the sub-tables (with their aliases) the caller reads itself."""
        keys = file_keys(cls)
        nested = nested or {}
        aliases = {**{n: f.metadata["aliases"] for n, f in keys.items()}, **nested}
        self.reject_unknown(table, path, [*keys, *nested], aliases)
        values = {}
        for name, f in keys.items():
            rule = f.metadata["rule"]
            if name in table:
                values[name] = self.check(rule, table[name], _join(path, name))
            elif name in defaults:
                values[name] = defaults[name]
            elif f.default is MISSING:
                self.fail(_join(path, name), f"missing (expected {rule.describe()})")
            else:
                values[name] = f.default
        return values

    def only_for(self, table: dict, keys, path: str, whom: str) -> None:
        for name in keys:
            if name in table:
                self.fail(_join(path, name), f"only for {whom}", table[name])

    def named_tables(self, raw: dict, name: str, required: bool) -> dict[str, dict]:
        """[name.KEY] tables, in file order."""
        value = raw.get(name, {})
        if not isinstance(value, dict):
            self.fail(name, f"expected a table of [{name}.NAME] tables", value)
        if required and not value:
            self.fail(name, f"missing (expected at least one [{name}.NAME] table)")
        for key, table in value.items():
            if not isinstance(table, dict):
                self.fail(_join(name, key), f"expected a table ([{name}.{key}])", table)
        return value

    def table_array(self, raw: dict, name: str, required: bool) -> list[dict]:
        """[[name]] tables, in file order."""
        value = raw.get(name, [])
        if not isinstance(value, list) or not all(isinstance(t, dict) for t in value):
            self.fail(name, f"expected an array of tables ([[{name}]])", value)
        if required and not value:
            self.fail(name, f"missing (expected at least one [[{name}]] table)")
        return value

    def unique_names(self, specs, path: str) -> None:
        seen = {}
        for i, spec in enumerate(specs):
            if spec.name in seen:
                self.fail(_join(_join(path, i), "name"),
                          f"duplicate name ({_join(path, seen[spec.name])} has it too)", spec.name)
            seen[spec.name] = i


MATERIAL_TABLES = {"look": ("appearance", "texture", "shading", "looks")}


def _look(r: Reader, table: dict, path: str) -> LookSpec | None:
    """The material's look table, if any: keys the kind does not use are errors."""
    from render.looks import keys_of

    raw = table.get("look")
    lpath = _join(path, "look")
    if raw is None:
        return None
    if not isinstance(raw, dict):
        r.fail(lpath, 'expected a table, e.g. look = { kind = "wood" }', raw)
    spec = LookSpec(**r.fields(LookSpec, raw, lpath))
    allowed = set(keys_of(spec.kind)) | {"kind"} | ({"fat_layer"} if spec.kind == "steak" else set())
    for k in raw:
        if k in file_keys(LookSpec) and k not in allowed:
            users = [kind for kind in LOOK_KINDS if k in keys_of(kind) or (k == "fat_layer" and kind == "steak")]
            r.fail(_join(lpath, k), f"only for kind = {' or '.join(map(format_value, users))} (this look is kind = "
                   f"{format_value(spec.kind)})", raw[k])
    if spec.kind == "bread":
        _bounds(r, raw, {"bounds_min": spec.bounds_min, "bounds_max": spec.bounds_max}, lpath)
    return spec


def _fat_sources(r: Reader, materials: dict, objects) -> dict[str, MaterialSpec]:
    """A steak look's fat is impurity layer `fat_layer` (default 0; -1: none) of the first object
    made of the material (its own material or a region's): resolved to (object, layer)."""
    out = dict(materials)
    for name, material in materials.items():
        look = material.look
        if look is None or look.kind != "steak" or look.fat_layer == -1:
            continue
        path = _join(_join(_join("materials", name), "look"), "fat_layer")
        index = next((i for i, o in enumerate(objects)
                      if o.material == name or any(reg.material == name for reg in o.regions)), None)
        layers = len(objects[index].impurity) if index is not None else 0
        wanted = 0 if look.fat_layer is None else look.fat_layer
        if wanted >= layers:
            if look.fat_layer is None:
                continue  # no layer to draw, none asked for: muscle only
            whose = (f"objects[{index}] (the first object made of '{name}') has "
                     f"{layers} impurity layer{'s' if layers != 1 else ''}" if index is not None
                     else f"no object is made of '{name}'")
            r.fail(path, f"no such impurity layer ({whose}; expected 0..{layers - 1} or -1 for no fat)"
                   if layers else f"no impurity layer to draw the fat from ({whose}; give the object an "
                   "[[objects.impurity]] layer, or -1 for no fat)", look.fat_layer)
        out[name] = dataclasses.replace(material, look=dataclasses.replace(look, fat_source=(index, wanted)))
    return out


def _materials(r: Reader, raw: dict) -> dict[str, MaterialSpec]:
    out = {}
    for name, table in r.named_tables(raw, "materials", required=True).items():
        path = _join("materials", name)
        spec = MaterialSpec(name=name, **r.fields(MaterialSpec, table, path, nested=MATERIAL_TABLES),
                            look=_look(r, table, path))
        if spec.strength_across is None:
            r.only_for(table, ("strength_exponent",), path, "materials with strength_across (this one's strength "
                       "does not depend on direction)")
        if not spec.plastic:
            r.only_for(table, ("flow_rate", "hardening"), path, "plastic materials (give a finite yield_stress)")
        out[name] = spec
    return out


def _object(r: Reader, table: dict, i: int, materials, base_dir: Path) -> ObjectSpec:
    path = _join("objects", i)
    values = r.fields(ObjectSpec, table, path, nested=OBJECT_TABLES, name=f"object{i}")
    if values["material"] not in materials:
        r.fail(_join(path, "material"), f"no such material ({suggest(values['material'], materials, have='have')})",
               values["material"])
    values["regions"] = _regions(r, table, path, materials)
    values["impurity"] = _impurities(r, table, path, base_dir)
    used = [materials[values["material"]]] + [materials[reg.material] for reg in values["regions"]]
    values["fibre"] = _fibre(r, table, path, used, generated="mesh" not in table, base_dir=base_dir)
    given = [k for k in ("shape", "mesh", "surface") if k in table]
    if len(given) > 1:
        r.fail(_join(path, given[1]), f"not with {_join(path, given[0])} (give exactly one of shape / mesh / surface)",
               table[given[1]])
    if values["mesh"]:
        r.only_for(table, ("size", "cell_size", "jitter", *ObjectSpec.SHAPE_KEYS), path,
                   "generated shapes (this object has a mesh)")
        values.update(shape="", mesh=_mesh_file(r, values["mesh"], _join(path, "mesh"), base_dir))
    elif values["surface"]:
        r.only_for(table, ObjectSpec.SHAPE_KEYS, path, "built-in shapes (this object is a surface)")
        values.update(shape="", surface=_surface_file(r, values["surface"], _join(path, "surface"), base_dir))
    else:
        r.only_for(table, ("scale",), path, f"mesh and surface objects (this one is shape = {format_value(values['shape'])})")
        values.update(mesh=None, surface=None)
        reject_foreign_keys(r, table, path, values["shape"])
        fill_defaults(values)
        if values["shape"] == "extrusion":
            check_extrusion(r, table, values, path)
            if values["outline_image"] is not None:
                values["outline_image"] = _image_file(r, values["outline_image"], _join(path, "outline_image"),
                                                      base_dir)
    obj = ObjectSpec(**values)
    check_jitter(r, table, obj, path)
    if obj.shape:
        check_dimensions(r, table, obj, path)
    return obj


def _regions(r: Reader, table: dict, path: str, materials) -> tuple[RegionSpec, ...]:
    raw = table.get("regions", [])
    rpath = _join(path, "regions")
    if not isinstance(raw, list) or not all(isinstance(t, dict) for t in raw):
        r.fail(rpath, "expected an array of tables ([[objects.regions]])", raw)
    regions = []
    for i, t in enumerate(raw):
        here = _join(rpath, i)
        spec = RegionSpec(**r.fields(RegionSpec, t, here))
        if spec.material not in materials:
            r.fail(_join(here, "material"), f"no such material ({suggest(spec.material, materials, have='have')})",
                   spec.material)
        for k in ("size", "radius", "axis", "height"):
            if k in t and k not in RegionSpec.KEYS_OF[spec.shape]:
                users = " or ".join(format_value(s) for s, keys in RegionSpec.KEYS_OF.items() if k in keys)
                r.fail(_join(here, k), f"only for shape = {users} (this region is shape = {format_value(spec.shape)})",
                       t[k])
        regions.append(spec)
    return tuple(regions)


def _bounds(r: Reader, raw: dict, values: dict, path: str) -> None:
    lo, hi = values["bounds_min"], values["bounds_max"]
    if (lo is None) != (hi is None):
        given = "bounds_min" if lo is not None else "bounds_max"
        r.fail(_join(path, given), "needs bounds_min and bounds_max together", raw[given])
    if lo is not None and not all(a < b for a, b in zip(lo, hi)):
        r.fail(_join(path, "bounds_max"), f"must be > {_join(path, 'bounds_min')} = {format_value(lo)} in every "
               "component", hi)


def _image_file(r: Reader, text: str, path: str, base_dir: Path) -> Path:
    file = (base_dir / text).resolve()
    if not file.is_file():
        r.fail(path, f"no such image file ({file})", text)
    return file


AXIS_PROJECTIONS = ("planar", "cylindrical", "volume")


def _impurities(r: Reader, table: dict, path: str, base_dir: Path) -> tuple[ImpuritySpec, ...]:
    raw = table.get("impurity", [])
    ipath = _join(path, "impurity")
    if isinstance(raw, dict):
        raw = [raw]
    if not isinstance(raw, list) or not all(isinstance(t, dict) for t in raw):
        r.fail(ipath, "expected an array of tables ([[objects.impurity]])", raw)
    layers = []
    for i, t in enumerate(raw):
        here = _join(ipath, i)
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
                r.fail(_join(here, k), f"only for {whom} layers (this one is {'procedural = ' + format_value(source) if source in ('gaussian_band', 'noise') else source})", t[k])
        if source in ("image", "slices"):
            if (values["projection"] == "volume") != (source == "slices"):
                r.fail(_join(here, "projection"), "volume goes with slices (a stack of images), and slices with "
                       "projection = \"volume\"", values["projection"])
            if "axis" in t and values["projection"] not in AXIS_PROJECTIONS:
                r.fail(_join(here, "axis"), f"only for projection = {' or '.join(map(format_value, AXIS_PROJECTIONS))} "
                       f"(this one is {format_value(values['projection'])})", t["axis"])
            _bounds(r, t, values, here)
        if source == "image":
            values["image"] = _image_file(r, values["image"], _join(here, "image"), base_dir)
        if values["strength_scale"] == 1.0 and values["stiffness_scale"] == 1.0:
            r.fail(here, "does nothing: give strength_scale or stiffness_scale (the factors where the impurity is 1)")
        layers.append(ImpuritySpec(**values))
    return tuple(layers)


def _fibre(r: Reader, table: dict, path: str, used: list, generated: bool, base_dir: Path) -> FibreSpec | None:
    """The object's fibre table, checked against the materials it is made of (fibres need a
    material with fibre_stiffness > 0 or strength_across, and such a material needs fibres) and
    its kind of mesh."""
    fpath = _join(path, "fibre")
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
            r.fail(_join(fpath, k), f"only for field = {users} (this one is field = {format_value(spec.field)})", raw[k])
    if not material.needs_fibres:
        whose = (f"its material '{material.name}' has neither fibre_stiffness > 0 nor strength_across" if len(used) == 1
                 else "none of its materials has fibre_stiffness > 0 or strength_across")
        r.fail(fpath, f"{whose}, so there are no fibres to orient (give the material fibre_stiffness > 0 or "
               "strength_across, or drop the table)", _ABSENT)
    if spec.field == "mesh" and generated:
        r.fail(_join(fpath, "field"), "only for objects read from a mesh file (this one is a generated shape)",
               spec.field)
    if spec.field == "image":
        if spec.image is None:
            r.fail(_join(fpath, "image"), "missing (expected the path of an image whose colours are directions)")
        if "axis" in raw and spec.projection not in AXIS_PROJECTIONS:
            r.fail(_join(fpath, "axis"), f"only for projection = \"planar\" or \"cylindrical\" (this one is "
                   f"{format_value(spec.projection)})", raw["axis"])
        _bounds(r, raw, {"bounds_min": spec.bounds_min, "bounds_max": spec.bounds_max}, fpath)
        spec = dataclasses.replace(spec, image=_image_file(r, spec.image, _join(fpath, "image"), base_dir))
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


def _constraint(r: Reader, table: dict, i: int) -> ConstraintSpec:
    path = _join("constraints", i)
    values = r.fields(ConstraintSpec, table, path, name=f"constraint{i}")
    lo, hi = values["region_min"], values["region_max"]
    if not all(a < b for a, b in zip(lo, hi)):
        r.fail(_join(path, "region_max"),
               f"must be > {_join(path, 'region_min')} = {format_value(lo)} in every component", hi)
    if values["type"] == "fixed":
        r.only_for(table, ("velocity", "until", "angular_velocity", "pivot"), path,
                   'type = "kinematic" (this constraint is "fixed")')
    return ConstraintSpec(**values)


def _settings(r: Reader, cls, table: dict, path: str, defaults: dict | None = None, **values):
    """A settings dataclass from its table (`defaults` for its keys the table leaves out, `values`
    for its fields that are no keys), with the checks across its keys it declares (check_keys:
    sim.keys.KeyProblem)."""
    settings = cls(**r.fields(cls, table, path, **(defaults or {})), **values)
    if hasattr(settings, "check_keys"):
        try:
            settings.check_keys(frozenset(table))
        except KeyProblem as bad:
            r.fail(_join(path, bad.key), bad.problem, bad.value)
    return settings


def _terms(r: Reader, raw: dict) -> dict:
    """Every term's settings (sim.terms.registry), read from its table; a [[table]] term's items
    named `<table minus s><i>` unless they say."""
    out = {}
    for table, e in TERM_TABLES.items():
        if e.many:
            items = tuple(_settings(r, e.settings, t, _join(table, i), {"name": f"{table.rstrip('s')}{i}"})
                          for i, t in enumerate(r.table_array(raw, table, required=False)))
            r.unique_names(items, table)
            out[e.name] = items
        else:
            out[e.name] = _settings(r, e.settings, r.table(raw, table), table)
    return out


def _check_camera(r: Reader, camera: CameraSpec) -> None:
    view = [t - p for t, p in zip(camera.target, camera.position)]
    if not any(view):
        r.fail("camera.target", "must differ from camera.position", camera.target)
    cross = (camera.up[1] * view[2] - camera.up[2] * view[1],
             camera.up[2] * view[0] - camera.up[0] * view[2],
             camera.up[0] * view[1] - camera.up[1] * view[0])
    if math.hypot(*cross) <= 1e-9 * math.hypot(*camera.up) * math.hypot(*view):
        r.fail("camera.up", f"must not be parallel to camera.target - camera.position = {format_value(view)}",
               camera.up)


def _check_substeps(r: Reader, fps: float, dt: float, preset: str = "") -> None:
    """dt must split a frame into whole substeps (substeps_per_frame = 1/(fps*dt)); a preset's
    fps is checked against scene.dt and named in the message."""
    ratio = 1.0 / (fps * dt)
    if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-6 * ratio:
        if preset:
            r.fail(_join(_join("presets", preset), "fps"), f"scene.dt = {format_value(dt)} must divide the frame "
                   f"time 1/fps = {format_value(1.0 / fps)} s into a whole number of substeps "
                   f"(1/(fps*scene.dt) = {ratio:.6g})", fps)
        r.fail("scene.dt", f"must divide the frame time 1/scene.fps = {format_value(1.0 / fps)} s "
               f"into a whole number of substeps (1/(scene.fps*scene.dt) = {ratio:.6g})", dt)


def _default_preset(r: Reader, scene_table: dict, chosen: str, presets: dict) -> str:
    path = "scene.default_preset"
    if "default_preset" not in scene_table:
        if presets and "quick" not in presets:
            r.fail(path, f"missing (expected one of the presets: {', '.join(presets)})")
        return "quick" if presets else ""
    if not presets and chosen:
        r.fail(path, 'no such preset (the file has no [presets.*] tables; expected "")', chosen)
    if presets and chosen not in presets:
        r.fail(path, f"no such preset ({suggest(chosen, presets, have='have')})", chosen)
    return chosen


def _top_level_hints() -> dict[str, tuple[str, ...]]:
    """A [scene] key written at the top (`frames = 24`) is answered with `scene.frames`."""
    hints: dict[str, list[str]] = {}
    plain = {t: e.settings for t, e in TERM_TABLES.items() if not e.many}
    for section, cls in {"scene": SceneSpec, **plain, **PLAIN_TABLES}.items():
        for name in file_keys(cls):
            hints.setdefault(f"{section}.{name}", []).append(name)
    return {target: tuple(names) for target, names in hints.items()}


def build_scene(raw: dict, label: str, source: Path) -> SceneSpec:
    """Validate a parsed TOML document. `label` prefixes messages; `source` is the file."""
    r = Reader(label)
    r.reject_unknown(raw, "", TOP_LEVEL, _top_level_hints())
    scene_table = r.table(raw, "scene")
    scene = r.fields(SceneSpec, scene_table, "scene", name=source.stem)
    _check_substeps(r, scene["fps"], scene["dt"])
    materials = _materials(r, raw)
    objects = tuple(_object(r, t, i, materials, source.parent)
                    for i, t in enumerate(r.table_array(raw, "objects", required=True)))
    r.unique_names(objects, "objects")
    materials = _fat_sources(r, materials, objects)
    constraints = tuple(_constraint(r, t, i)
                        for i, t in enumerate(r.table_array(raw, "constraints", required=False)))
    r.unique_names(constraints, "constraints")
    terms = _terms(r, raw)
    plain = {name: _settings(r, cls, r.table(raw, name), name) for name, cls in PLAIN_TABLES.items()
             if cls is not SolverSettings}
    plain["solver"] = _settings(r, SolverSettings, r.table(raw, "solver"), "solver", dt=scene["dt"],
                                gravity=scene["gravity"])
    _check_camera(r, plain["camera"])
    presets = {name: PresetSpec(name=name, **r.fields(PresetSpec, t, _join("presets", name)))
               for name, t in r.named_tables(raw, "presets", required=False).items()}
    for name, p in presets.items():
        if p.fps is not None:
            _check_substeps(r, p.fps, scene["dt"], preset=name)
    scene["default_preset"] = _default_preset(r, scene_table, scene["default_preset"], presets)
    return SceneSpec(source=source, materials=materials, objects=objects, constraints=constraints,
                     terms=terms, presets=presets, **scene, **plain)


def _builtin_paths() -> dict[str, Path]:
    return {p.stem: p for p in sorted(scenes_dir().glob("*.toml"))}


def _locate(arg) -> tuple[Path, str]:
    """(file, label for messages): an existing file, else a built-in scene by name."""
    text = str(arg)
    path = Path(text).expanduser()
    builtins = _builtin_paths()
    bare_name = Path(text).name == text and not text.endswith(".toml")
    if path.is_file():
        return path, text
    if bare_name and text in builtins:
        return builtins[text], f"{text}.toml"
    if path.is_dir():
        raise UserError(f"{text}: is a folder (expected a .toml scene file)")
    if bare_name:
        raise UserError(f"{text}: no such scene file or built-in scene "
                        f"({suggest(text, builtins, have='built-in scenes')})")
    raise UserError(f"{text}: no such scene file (built-in scenes: {', '.join(builtins) or 'none'})")


def resolve_scene_path(arg) -> Path:
    """The scene file `arg` names: a path to a .toml, or a built-in scene name ("slab")."""
    return _locate(arg)[0].resolve()


def _read_toml(path: Path, label: str) -> dict:
    try:
        text = path.read_bytes().decode("utf-8-sig")  # a BOM (Windows editors) is not a statement
    except OSError as err:
        raise UserError(f"{label}: cannot read ({err.strerror})") from None
    except UnicodeDecodeError:
        raise UserError(f"{label}: not a UTF-8 text file (expected a TOML scene file)") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        reason = str(err)
        where = re.fullmatch(r"(.*) \((at line \d+, column \d+|at end of document)\)", reason, flags=re.S)
        reason = f" {where[2]}: {where[1]}" if where else f": {reason}"
        raise UserError(f"{label}: invalid TOML{reason}".replace("\n", " ")) from None


def load_scene(arg) -> SceneSpec:
    """`arg`: a built-in scene name ("slab") or a path to a .toml file."""
    path, label = _locate(arg)
    return build_scene(_read_toml(path, label), label, path.resolve())


def builtin_scenes() -> list[tuple[str, str, Path]]:
    """(name, description, file) of assets/scenes/*.toml. The description is read without
    validating the whole file, so one broken scene does not hide the others."""
    found = []
    for name, path in _builtin_paths().items():
        try:
            description = tomllib.loads(path.read_text("utf-8-sig")).get("scene", {}).get("description", "")
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, AttributeError):
            description = f"(unreadable: see `fissure check {name}`)"
        found.append((name, description if isinstance(description, str) else "", path))
    return found
