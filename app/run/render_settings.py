"""Scene spec -> render settings (camera, key light, style with each material's look), and their
record in the run folder (render.json) so `fissure render DIR` can re-render without the scene or
the simulation.

A look that draws a field of rest space the scene defines (a steak's fat: the impurity layer that
weakens it) gets it from here as a function of rest points: the layer rebuilt as sim.model.impurity
builds it for the physics (same image, channel, projection, bounds), so the fat drawn is where the
edges are weak. render.json records the layer by the path of its image(s) and their sha256, not
the pixels: an impurity image may be 16k pixels on a side, and the record stays small and
readable; a re-render whose image has since changed or moved is refused with one line."""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from fissure.app.errors import UserError
from fissure.render.atomic import write_json
from fissure.render.camera import Camera, Light
from fissure.render.looks import Look
from fissure.render.style import Style

RENDER_JSON = "render.json"


def render_settings(spec, mesh=None) -> tuple[Camera, Light, Style, tuple[int, int]]:
    """`mesh` (the scene's merged rest mesh, sim.model.mesh.TetMesh) gives the looks their rest-space
    defaults (a wood's axis origin, a bread's bounds: the material's rest bounding box); without
    it they come from the generated objects' boxes."""
    first = next(iter(spec.materials.values()))
    c = spec.camera
    cam = Camera(position=tuple(c.position), target=tuple(c.target), up=tuple(c.up), fov_deg=c.fov,
                 path=tuple(map(tuple, c.path)), target_path=tuple(map(tuple, c.target_path)))
    light = Light(direction=tuple(spec.light.direction), intensity=spec.light.intensity, ambient=spec.light.ambient)
    r = spec.render
    looks = material_looks(spec, mesh)
    style = Style(surface_color=tuple(first.color), interior_color=tuple(first.interior_color),
                  material_colors=tuple((tuple(m.color), tuple(m.interior_color)) for m in spec.materials.values()),
                  ground_color=tuple(r.ground_color), ground_height=spec.ground.height,
                  background_top=tuple(r.background_top), background_bottom=tuple(r.background_bottom),
                  supersample=r.supersample, shadow_map=r.shadow_map, ground=spec.ground.enabled,
                  looks=looks if any(not look.plain for look in looks) else ())
    return cam, light, style, tuple(r.res)


def material_bounds(spec, mesh=None) -> dict[int, tuple]:
    """{material id: (lo, hi)} rest bounding box of each material's tets (or, without a mesh, of
    the generated objects made of it)."""
    out = {}
    if mesh is not None:
        for m in np.unique(mesh.tet_material):
            points = mesh.X[mesh.T[mesh.tet_material == m]].reshape(-1, 3)
            out[int(m)] = (tuple(points.min(axis=0)), tuple(points.max(axis=0)))
        return out
    ids = {name: i for i, name in enumerate(spec.materials)}
    for obj in spec.objects:
        if obj.generated:
            lo, hi = np.subtract(obj.center, np.divide(obj.size, 2)), np.add(obj.center, np.divide(obj.size, 2))
            m = ids[obj.material]
            if m in out:
                lo, hi = np.minimum(lo, out[m][0]), np.maximum(hi, out[m][1])
            out[m] = (tuple(lo), tuple(hi))
    return out


def material_looks(spec, mesh=None) -> tuple[Look, ...]:
    """The Look of each material, in material order, with the rest-space defaults filled in."""
    bounds = material_bounds(spec, mesh)
    looks = []
    for m, (name, material) in enumerate(spec.materials.items()):
        look_spec = material.look
        if look_spec is None or look_spec.kind == "plain":
            looks.append(Look())
            continue
        params = look_spec.params()
        lo, hi = bounds.get(m, ((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5)))
        centre = tuple(float(v) for v in np.add(lo, hi) / 2)
        if look_spec.kind == "wood" and params.get("origin") is None:
            params["origin"] = centre
        if look_spec.kind in ("wood", "steak") and params.get("axis") is None:
            axis = uniform_fibre(spec, name)
            if axis is not None:
                params["axis"] = axis
        if look_spec.kind == "bread":
            params.setdefault("bounds_min", tuple(map(float, lo)))
            params.setdefault("bounds_max", tuple(map(float, hi)))
        looks.append(Look(look_spec.kind, params))
    return tuple(looks)


def uniform_fibre(spec, material: str) -> tuple | None:
    """The fibre direction of the first object made of `material` whose fibres are `uniform` (a
    wood's grain, a steak's fibres: the axis their look streaks along when it gives none)."""
    for obj in spec.objects:
        fibre = getattr(obj, "fibre", None)
        if obj.material == material and fibre is not None and fibre.field == "uniform":
            return tuple(float(v) for v in fibre.direction)
    return None


def field_records(spec, mesh) -> dict[int, dict]:
    """{material id: record of the impurity layer its look draws (steak fat)}, for the materials
    whose look names one. The layer is the one the physics uses (mesh.impurity, sim.model.impurity)."""
    out = {}
    bindings = list(mesh.impurity) if mesh is not None else []
    start = 0
    first_binding = []
    for obj in spec.objects:
        first_binding.append(start)
        start += len(obj.impurity)
    for m, material in enumerate(spec.materials.values()):
        look_spec = material.look
        if look_spec is None or look_spec.kind != "steak" or look_spec.fat_source is None:
            continue
        obj_index, layer_index = look_spec.fat_source
        obj = spec.objects[obj_index]
        layer_spec = obj.impurity[layer_index]
        binding = bindings[first_binding[obj_index] + layer_index]
        out[m] = _record(layer_spec, binding.layer, spec.source.parent)
    return out


def _record(layer_spec, layer, base_dir: Path) -> dict:
    """What layer_field needs to rebuild a sim.model.impurity.Layer's values."""
    if layer.image is None:
        keys = {"gaussian_band": ("center", "axis", "width"), "noise": ("scale", "octaves", "seed")}[layer.procedural]
        record = {"procedural": layer.procedural}
        for k in keys:
            value = getattr(layer, k)
            record[k] = list(value) if isinstance(value, tuple) else value
        return record
    p = layer.projection
    record = {"channel": layer_spec.channel, "invert": layer_spec.invert, "gamma": layer_spec.gamma,
              "projection": {"kind": p.kind, "axis": p.axis if isinstance(p.axis, str) else list(p.axis),
                             "lo": [float(v) for v in p.lo], "hi": [float(v) for v in p.hi]}}
    if layer_spec.source == "image":
        record["image"] = str(layer_spec.image)
        record["sha256"] = _sha256(layer_spec.image)
    else:
        from fissure.app.build.images import slice_paths

        record["slices"] = str((base_dir / layer_spec.slices).resolve())
        record["sha256"] = _sha256(*slice_paths(layer_spec.slices, base_dir, "slices"))
    return record


def _sha256(*paths) -> str:
    digest = hashlib.sha256()
    for path in paths:
        digest.update(Path(path).read_bytes())
    return digest.hexdigest()


def layer_field(record: dict, what: str = "render.json fields"):
    """A function of rest points f64[n, 3] -> values [n] in [0, 1]: the impurity layer `record`
    describes, evaluated by sim.model.impurity exactly as for the physics."""
    from fissure.app.build.images import channel_values, read_image, read_volume
    from fissure.sim.model.impurity import Layer, Projection

    if "procedural" in record:
        kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in record.items()}
        return Layer(**kwargs).values
    if "image" in record:
        path = Path(record["image"])
        _check_unchanged(record, [path], what)
        image = channel_values(read_image(path, what), record["channel"], record["invert"], record["gamma"], what,
                               path)
    else:
        from fissure.app.build.images import slice_paths

        folder = Path(record["slices"])
        _check_unchanged(record, slice_paths(str(folder), Path("/"), what), what)
        image = read_volume(str(folder), Path("/"), record["channel"], record["invert"], record["gamma"], what)
    p = record["projection"]
    axis = p["axis"] if isinstance(p["axis"], str) else tuple(p["axis"])
    projection = Projection(p["kind"], axis, tuple(p["lo"]), tuple(p["hi"]))
    return Layer(image=image, projection=projection).values


def _check_unchanged(record: dict, paths, what: str) -> None:
    if "sha256" not in record:
        return
    missing = [p for p in paths if not Path(p).is_file()]
    if missing:
        raise UserError(f"{what}: {missing[0]}: no such image file (the run drew the fat from it; it has moved)")
    if _sha256(*paths) != record["sha256"]:
        raise UserError(f"{what}: {paths[0]} has changed since the run (its sha256 differs from render.json's): "
                        "the fat would no longer be where the physics weakened the steak")


def fields_of(records: dict) -> dict:
    """{material id: field function} of render.json's field records."""
    return {int(m): layer_field(rec, f"render.json fields.{m}") for m, rec in records.items()}


def save(run_dir: Path, camera: Camera, light: Light, style: Style, res, fields: dict | None = None,
         materials=()) -> None:
    """`materials`: the materials' names in id order (what exports name them by)."""
    write_json(run_dir / RENDER_JSON, {"camera": asdict(camera), "light": asdict(light), "style": style.as_dict(),
                                       "res": list(res), "fields": {str(m): r for m, r in (fields or {}).items()},
                                       "materials": list(materials)})


def load(run_dir: Path) -> tuple[Camera, Light, Style, tuple[int, int]]:
    return load_all(run_dir)[:4]


def load_all(run_dir: Path):
    """(camera, light, style, res, field records) of a run folder's render.json."""
    path = Path(run_dir) / RENDER_JSON
    if not path.is_file():
        raise UserError(f"{path}: no such file (is {run_dir} the output folder of `fissure run`?)")
    try:
        data = json.loads(path.read_text())
        tup = lambda d: {k: _tuples(v) if isinstance(v, list) and k != "looks" else v for k, v in d.items()}  # noqa: E731
        return (Camera(**tup(data["camera"])), Light(**tup(data["light"])), Style(**tup(data["style"])),
                tuple(data["res"]), dict(data.get("fields", {})))
    except (ValueError, KeyError, TypeError, AttributeError) as err:
        raise UserError(f"{path}: not a fissure render record ({err})") from None


def _tuples(value: list) -> tuple:
    """A JSON list as a tuple, its lists too (a camera path's keyframes)."""
    return tuple(_tuples(v) if isinstance(v, list) else v for v in value)
