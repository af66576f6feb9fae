"""Scene files: TOML -> validated, frozen SceneSpec. Every problem is one UserError line,
`<file>: <key path> = <value>: <what was expected>`; unknown tables and keys are errors with a
did-you-mean. The dataclasses (with each key's rule) are in app/scene/specs.py, the rules in
sim/keys.py; this module walks the file's tables and checks what spans several keys."""
from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from fissure.app.errors import UserError
from fissure.app.paths import scenes_dir, unusable_name
from fissure.app.scene.materials import LOOK_KINDS, LookSpec, MaterialSpec
from fissure.app.scene.objects import FibreSpec, ImpuritySpec, ObjectSpec, RegionSpec
from fissure.app.scene.read_objects import check_bounds, read_object
from fissure.app.scene.reader import Reader, join, read_settings
from fissure.app.scene.specs import (
    CameraSpec,
    LightSpec,
    MeasureSpec,
    PresetSpec,
    PropSpec,
    RenderSpec,
    SceneSpec,
    parse_res,
)
from fissure.sim.fracture.settings import FractureSettings
from fissure.sim.keys import FolderName, file_keys, format_value, suggest
from fissure.sim.model.constraints import Constraint
from fissure.sim.solver.settings import SolverSettings
from fissure.sim.terms import registry

__all__ = [
    "CameraSpec", "LightSpec", "MaterialSpec", "ObjectSpec", "PresetSpec", "RenderSpec",
    "SceneSpec", "builtin_scenes", "load_scene", "parse_res", "resolve_scene_path", "scene_from_table",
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
    "[objects.regions]": RegionSpec, "[objects.impurity]": ImpuritySpec, "[constraints]": Constraint,
    "[props]": PropSpec,
    **{(f"[{t}]" if e.many else t): e.settings for t, e in TERM_TABLES.items()}, **PLAIN_TABLES,
    "presets.NAME": PresetSpec,
}
TOP_LEVEL = tuple(dict.fromkeys(name.strip("[]").split(".")[0] for name in SECTIONS))
MATERIAL_TABLES = {"look": ("appearance", "texture", "shading", "looks")}


def _look(r: Reader, table: dict, path: str) -> LookSpec | None:
    """The material's look table, if any: keys the kind does not use are errors."""
    from fissure.render.looks import keys_of

    raw = table.get("look")
    lpath = join(path, "look")
    if raw is None:
        return None
    if not isinstance(raw, dict):
        r.fail(lpath, 'expected a table, e.g. look = { kind = "wood" }', raw)
    spec = LookSpec(**r.fields(LookSpec, raw, lpath))
    allowed = set(keys_of(spec.kind)) | {"kind"} | ({"fat_layer"} if spec.kind == "steak" else set())
    for k in raw:
        if k in file_keys(LookSpec) and k not in allowed:
            users = [kind for kind in LOOK_KINDS if k in keys_of(kind) or (k == "fat_layer" and kind == "steak")]
            r.fail(join(lpath, k), f"only for kind = {' or '.join(map(format_value, users))} (this look is kind = "
                   f"{format_value(spec.kind)})", raw[k])
    if spec.kind == "bread":
        check_bounds(r, raw, {"bounds_min": spec.bounds_min, "bounds_max": spec.bounds_max}, lpath)
    return spec


def _fat_sources(r: Reader, materials: dict, objects) -> dict[str, MaterialSpec]:
    """A steak look's fat is impurity layer `fat_layer` (default 0; -1: none) of the first object
    made of the material (its own material or a region's): resolved to (object, layer)."""
    out = dict(materials)
    for name, material in materials.items():
        look = material.look
        if look is None or look.kind != "steak" or look.fat_layer == -1:
            continue
        path = join(join(join("materials", name), "look"), "fat_layer")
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
        path = join("materials", name)
        spec = MaterialSpec(name=name, **r.fields(MaterialSpec, table, path, nested=MATERIAL_TABLES),
                            look=_look(r, table, path))
        if spec.strength_across is None:
            r.only_for(table, ("strength_exponent",), path, "materials with strength_across (this one's strength "
                       "does not depend on direction)")
        if not spec.plastic:
            r.only_for(table, ("flow_rate", "hardening", "hardening_modulus"), path, "plastic materials (give a finite yield_stress)")
        out[name] = spec
    return out


def _constraint(r: Reader, table: dict, i: int) -> Constraint:
    return read_settings(r, Constraint, table, join("constraints", i), {"name": f"constraint{i}"})


def _terms(r: Reader, raw: dict) -> dict:
    """Every term's settings (sim.terms.registry), read from its table; a [[table]] term's items
    named `<table minus s><i>` unless they say."""
    out = {}
    for table, e in TERM_TABLES.items():
        if e.many:
            tables = r.table_array(raw, table, required=False)
            limit = getattr(e.settings, "MAX_ITEMS", None)
            if limit is not None and len(tables) > limit:
                r.fail(table, f"{len(tables)} [[{table}]] tables: at most {limit}")
            items = tuple(read_settings(r, e.settings, t, join(table, i), {"name": f"{table.rstrip('s')}{i}"})
                          for i, t in enumerate(tables))
            r.unique_names(items, table)
            out[e.name] = items
        else:
            out[e.name] = read_settings(r, e.settings, r.table(raw, table), table)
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
            r.fail(join(join("presets", preset), "fps"), f"scene.dt = {format_value(dt)} must divide the frame "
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
    if "name" not in scene_table:  # the file's stem names its outputs: it must be a folder name too
        r.check(FolderName(), source.stem, "scene.name (the file's stem; set [scene] name)")
    scene = r.fields(SceneSpec, scene_table, "scene", name=source.stem)
    _check_substeps(r, scene["fps"], scene["dt"])
    materials = _materials(r, raw)
    objects = tuple(read_object(r, t, i, materials, source.parent)
                    for i, t in enumerate(r.table_array(raw, "objects", required=True)))
    r.unique_names(objects, "objects")
    materials = _fat_sources(r, materials, objects)
    constraints = tuple(_constraint(r, t, i)
                        for i, t in enumerate(r.table_array(raw, "constraints", required=False)))
    r.unique_names(constraints, "constraints")
    props = tuple(read_settings(r, PropSpec, t, join("props", i), {"name": f"prop{i}"})
                  for i, t in enumerate(r.table_array(raw, "props", required=False)))
    r.unique_names(props, "props")
    terms = _terms(r, raw)
    not_keys = {"solver": {"dt": scene["dt"], "gravity": scene["gravity"]}}  # the [scene] table's
    plain = {name: read_settings(r, cls, r.table(raw, name), name, **not_keys.get(name, {}))
             for name, cls in PLAIN_TABLES.items()}
    _check_camera(r, plain["camera"])
    presets = {name: PresetSpec(name=name, **r.fields(PresetSpec, t, join("presets", name)))
               for name, t in r.named_tables(raw, "presets", required=False).items()}
    for name, p in presets.items():
        if p.fps is not None:
            _check_substeps(r, p.fps, scene["dt"], preset=name)
    scene["default_preset"] = _default_preset(r, scene_table, scene["default_preset"], presets)
    return SceneSpec(source=source, materials=materials, objects=objects, constraints=constraints, props=props,
                     terms=terms, presets=presets, **scene, **plain)


def _builtin_paths() -> dict[str, Path]:
    return {p.stem: p for p in sorted(scenes_dir().glob("*.toml"))}


def _locate(arg) -> tuple[Path, str]:
    """(file, label for messages): an existing file, else a built-in scene by name."""
    text = str(arg)
    path = Path(text).expanduser()
    builtins = _builtin_paths()
    bare_name = Path(text).name == text and not text.endswith(".toml")
    why = unusable_name(path)
    if why:
        raise UserError(f"{text!r}: not a usable file name ({why})")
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
    except RecursionError:
        raise UserError(f"{label}: invalid TOML: nested too deeply to read") from None
    except tomllib.TOMLDecodeError as err:
        reason = str(err)
        where = re.fullmatch(r"(.*) \((at line \d+, column \d+|at end of document)\)", reason, flags=re.S)
        reason = f" {where[2]}: {where[1]}" if where else f": {reason}"
        raise UserError(f"{label}: invalid TOML{reason}".replace("\n", " ")) from None


def load_scene(arg, settings=()) -> SceneSpec:
    """`arg`: a built-in scene name ("slab") or a path to a .toml file; `settings`: `--set
    KEY=VALUE` texts, applied to the file before it is validated (app.scene.overrides)."""
    from fissure.app.scene.overrides import parse_setting

    path, label = _locate(arg)
    return scene_from_table(_read_toml(path, label), label, path.resolve(), [parse_setting(t) for t in settings])


def scene_from_table(raw: dict, label: str, source: Path, settings=()) -> SceneSpec:
    """A scene from its parsed TOML document `raw` (`source`: the file it stands for: its folder
    holds the files the scene names, its stem names the scene unless [scene] name does), with the
    `settings` (app.scene.overrides.Setting) applied before it is validated."""
    from fissure.app.scene.overrides import apply_settings

    if not settings:
        return build_scene(raw, label, source)
    raw, pinned = apply_settings(raw, list(settings))
    spec = build_scene(raw, f"{label} with --set", source)
    return dataclasses.replace(spec, pinned=pinned, settings=tuple(s.text for s in settings))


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
