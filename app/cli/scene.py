"""`fissure check FILE_OR_NAME [--preset P] [--json]` and `fissure scenes`."""
from __future__ import annotations

import sys

from fissure.app.scene.overrides import add_set_flag


def register(subparsers) -> None:
    check = subparsers.add_parser("check", help="validate a scene file and print a short summary",
                                  description="Validate a scene file (or built-in scene) and summarise it.")
    check.add_argument("scene", metavar="FILE_OR_NAME", help="a .toml scene file or a built-in scene name")
    check.add_argument("--preset", default=None,
                       help="apply this [presets.NAME] table (default: the scene's default_preset)")
    check.add_argument("--max-memory", default=None,
                       help="refuse a scene whose run would need more memory than this, e.g. 8G (default: what is free)")
    add_set_flag(check)
    check.add_argument("--json", action="store_true",
                       help="print one JSON object (tets, vertices, edges, dt, materials, objects and their bounds) "
                            "instead of the summary")
    check.set_defaults(handler=run_check)
    scenes = subparsers.add_parser("scenes", help="list the built-in scenes",
                                   description="List the built-in scenes (assets/scenes/*.toml).")
    scenes.set_defaults(handler=run_scenes)


def _vec(values) -> str:
    from fissure.sim.keys import format_value

    return "(" + ", ".join(format_value(v) for v in values) + ")"


def _turn_text(c) -> str:
    """A kinematic constraint's rotation, if it has one: rate, axis and pivot."""
    if not any(c.angular_velocity):
        return ""
    pivot = "the region's centre" if c.pivot is None else _vec(c.pivot)
    return f", turning at {_vec(c.angular_velocity)} rad/s about {pivot}"


def _fibre_text(fibre) -> str:
    if fibre is None:
        return ""
    if fibre.field == "uniform":
        return f", fibres along {_vec(fibre.direction)}"
    if fibre.field == "mesh":
        return ", fibres from the mesh file"
    return f", {fibre.field} fibres about the axis {_vec(fibre.axis)} through {_vec(fibre.origin)} (from its center)"


def _impurity_text(layer) -> str:
    from fissure.sim.keys import format_value as f

    if layer.source == "image":
        what = f"image {layer.image.name}, {layer.projection} projection"
    elif layer.source == "slices":
        what = f"slices {layer.slices}, volume along {layer.axis}"
    elif layer.source == "gaussian_band":
        what = f"gaussian band across {layer.axis}, width {f(layer.width)} m"
    else:
        what = f"noise of scale {f(layer.scale)} m, {layer.octaves} octaves"
    effect = [f"strength x{f(layer.strength_scale)}" if layer.strength_scale != 1 else "",
              f"stiffness x{f(layer.stiffness_scale)}" if layer.stiffness_scale != 1 else ""]
    return f"{what}: {', '.join(e for e in effect if e)} where it is 1"


def _made_text(o) -> str:
    """What an object is made from, e.g. `cylinder radius 0.5 m, height 1.0 m, axis y, cell 0.05 m`."""
    from fissure.sim.keys import format_value as f

    if o.mesh is not None:
        return f"mesh {o.mesh}, scale {f(o.scale)}"
    if o.surface is not None:
        return f"surface {o.surface}, scale {f(o.scale)}, cell {f(o.cell_size)} m"
    if o.shape == "box":
        return f"box {' x '.join(map(f, o.size))} m, cell {f(o.cell_size)} m"
    dims = []
    for k in o.KEYS_OF[o.shape]:
        v = getattr(o, k)
        if v is None:
            continue
        if k == "outline":
            dims.append(f"outline of {len(v)} points")
        elif k == "outline_image":
            dims.append(f"silhouette of {v.name}")
        elif k == "axis":
            dims.append(f"axis {v if isinstance(v, str) else _vec(v)}")
        elif k == "flutes":
            dims.append(f"{v} flutes")
        elif k == "size":
            dims.append(f"size {' x '.join(map(f, v))} m")
        else:
            dims.append(f"{k.replace('_', ' ')} {_vec(v) if isinstance(v, tuple) else f(float(f'{v:.6g}'))} m")
    return f"{o.shape} {', '.join(dims)}, cell {f(o.cell_size)} m"


def mesh_lines(spec, parts) -> list[str]:
    """Per object: its tets, vertices, edges and their quality."""
    return [f"  mesh       {q['n_tets']} tets, {q['n_vertices']} vertices, {q['n_edges']} edges; dihedral angles "
            f"{q['min_dihedral']:.1f}..{q['max_dihedral']:.1f} deg, shortest edge {q['shortest_edge']:.3g} m, "
            f"volume {q['volume']:.4g} m^3; {_thinnest_text(part)}" for q, part in zip(_qualities(parts), parts)]


def _thinnest_text(part) -> str:
    from fissure.sim.model.thickness import PROBE_CELLS

    thin = part.thinnest
    if thin is None or thin.cells == float("inf"):
        return f"over {PROBE_CELLS:g} cells through everywhere"
    return f"{thin.cells:.1f} cells through its thinnest part ({thin.thickness:.3g} m)"


def _edge_count(T) -> int:
    import numpy as np

    T = np.asarray(T, dtype=np.int64)
    n = int(T.max()) + 1 if len(T) else 1
    pairs = np.sort(T[:, [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]].reshape(-1, 2), axis=1)
    return int(len(np.unique(pairs[:, 0] * n + pairs[:, 1])))


def _qualities(parts) -> list[dict]:
    from fissure.sim.model.quality import mesh_quality

    out = []
    for part in parts:
        q = mesh_quality(part.X, part.T).to_dict()
        q["n_edges"] = _edge_count(part.T)
        out.append(q)
    return out


def report(spec, parts, estimate) -> dict:
    """What `fissure check --json` prints: what the scene will do, for tools."""
    import numpy as np

    qualities = _qualities(parts)
    X = np.concatenate([p.X for p in parts])
    objects = []
    for o, part, q in zip(spec.objects, parts, qualities):
        objects.append({"name": o.name, "kind": o.kind, "material": o.material,
                        "cell_size": o.cell_size if o.generated else None,
                        "n_tets": q["n_tets"], "n_vertices": q["n_vertices"], "n_edges": q["n_edges"],
                        "volume": q["volume"], "min_dihedral": q["min_dihedral"], "max_dihedral": q["max_dihedral"],
                        "shortest_edge": q["shortest_edge"], **_thinnest_record(part),
                        "bounds": {"min": part.X.min(axis=0).tolist(), "max": part.X.max(axis=0).tolist()}})
    materials = [{"name": m.name, "E": m.E, "nu": m.nu, "density": m.density, "strength": m.strength}
                 for m in spec.materials.values()]
    return {"scene": spec.name, "file": str(spec.source), "preset": spec.preset, "seed": spec.seed,
            "frames": spec.frames, "fps": spec.fps, "dt": spec.dt, "substeps_per_frame": spec.substeps_per_frame,
            "n_tets": sum(q["n_tets"] for q in qualities), "n_vertices": sum(q["n_vertices"] for q in qualities),
            "n_edges": sum(q["n_edges"] for q in qualities),
            "min_dihedral": min(q["min_dihedral"] for q in qualities),
            "max_dihedral": max(q["max_dihedral"] for q in qualities),
            "shortest_edge": min(q["shortest_edge"] for q in qualities),
            "bounds": {"min": X.min(axis=0).tolist(), "max": X.max(axis=0).tolist()},
            "memory_bytes": estimate.bytes, "image_bytes": estimate.image_bytes, "materials": materials, "objects": objects}


def _thinnest_record(part) -> dict:
    """check --json's `thinnest` (m) and `cells_through` of an object (null: thicker than the probe)."""
    thin = part.thinnest
    finite = thin is not None and thin.cells != float("inf")
    return {"thinnest": round(thin.thickness, 6) if finite else None,
            "cells_through": round(thin.cells, 3) if finite else None}


def summary_lines(spec, meshes: list[str] | None = None) -> list[str]:
    """A few lines a TD can check a scene against before running it (with `meshes`, each
    object's mesh line after its own)."""
    from fissure.sim.keys import format_value as f

    lines = [f"scene        {spec.name}: {spec.description}" if spec.description else f"scene        {spec.name}",
             f"file         {spec.source}",
             f"preset       {spec.preset or '(none)'}" + (f" (presets: {', '.join(spec.presets)})" if spec.presets else ""),
             f"time         {spec.frames} frames at {f(spec.fps)} fps = {f(spec.frames / spec.fps)} s; "
             f"dt = {f(spec.dt)} s, {spec.substeps_per_frame} substeps per frame; seed {spec.seed}"]
    for m in spec.materials.values():
        fibre = f" + fibres (fibre_stiffness {f(m.fibre_stiffness)})" if m.fibre_stiffness > 0 else ""
        if m.strength_across is not None:
            fibre += f", strength across the fibres {f(m.strength_across)} Pa (exponent {f(m.strength_exponent)})"
        if m.plastic:
            strain = f", hardening modulus {f(m.hardening_modulus)} Pa" if m.hardening_modulus > 0 else ""
            fibre += (f", plastic above {f(m.yield_stress)} Pa (flow rate {f(m.flow_rate)}, hardening "
                      f"{f(m.hardening)} 1/s{strain})")
        lines.append(f"material     {m.name}: {m.terms[0]}{fibre}, E = {f(m.E)} Pa, nu = {f(m.nu)}, density = {f(m.density)} "
                     f"kg/m^3, strength = {f(m.strength)} Pa (Weibull shape {f(m.weibull_shape)})")
        if m.look is not None and m.look.kind != "plain":
            fat = ""
            if m.look.fat_source is not None:
                fat = f", fat from objects[{m.look.fat_source[0]}].impurity[{m.look.fat_source[1]}]"
            lines.append(f"  look       {m.look.kind}{fat}")
    for i, o in enumerate(spec.objects):
        lines.append(f"object       {o.name}: {_made_text(o)}, at {_vec(o.center)}, material {o.material}"
                     f"{_fibre_text(o.fibre)}")
        for reg in o.regions:
            lines.append(f"  region     {reg.shape} of {reg.material} at {_vec(reg.center)} (from the object's center)")
        for layer in o.impurity:
            lines.append(f"  impurity   {_impurity_text(layer)}")
        if meshes:
            lines.append(meshes[i])
    for c in spec.constraints:
        until = "never released" if c.until == float("inf") else f"released at {f(c.until)} s"
        path = f", path {' '.join(_vec(k) for k in c.path)}" if c.path else ""
        motion = ("" if c.type == "fixed" else f"{path}, {until}" if c.path
                  else f", velocity {_vec(c.velocity)} m/s{_turn_text(c)}, {until}")
        lines.append(f"constraint   {c.name}: {c.type}, region {_vec(c.region_min)} .. {_vec(c.region_max)}{motion}")
    for c in spec.colliders:
        motion = (f"keyframes {' '.join(_vec(k) for k in c.keyframes)}" if c.keyframes
                  else f"at {_vec(c.center)}, velocity {_vec(c.velocity)} m/s")
        lines.append(f"collider     {c.name}: {c.shape} {_vec(c.size or ())} m, {motion}, friction {f(c.friction)}")
    r = spec.render
    lines.append(f"render       {r.res[0]}x{r.res[1]}, supersample {r.supersample}, shadow map {r.shadow_map}")
    return lines


def resources_line(tets: int, estimate) -> str:
    """The tets meshed and the memory the run was estimated to need (before meshing), the images' share named."""
    images = f", {estimate.image_bytes / 1e9:.2g} GB of it images" if estimate.image_bytes else ""
    return f"resources    {tets} tets; the run needs about {estimate.bytes / 1e9:.2g} GB{images}"


def run_check(args) -> int:
    from fissure.app.build.images import check_images
    from fissure.app.build.inputs import build_parts
    from fissure.app.run.guards import check_resources, parse_memory
    from fissure.app.scene.load import load_scene

    spec = load_scene(args.scene, args.settings).with_overrides(preset=args.preset)
    limit = parse_memory(args.max_memory) if args.max_memory is not None else None
    estimate = check_resources(spec, limit)
    images = check_images(spec)
    parts = build_parts(spec)  # meshes every object (cached), as a run would
    for part in parts:
        for warning in part.warnings:
            print(f"fissure: warning: {warning}", file=sys.stderr)
    if args.json:
        import json

        print(json.dumps(report(spec, parts, estimate), indent=2))
        return 0
    print("\n".join(summary_lines(spec, mesh_lines(spec, parts))))
    print(resources_line(sum(p.n_tets for p in parts), estimate))
    if images:
        print(f"images       {images} read and checked")
    print(f"ok: {args.scene} is a valid scene")
    return 0


def run_scenes(args) -> int:
    from fissure.app.scene.load import builtin_scenes

    found = builtin_scenes()
    width = max((len(name) for name, _, _ in found), default=0)
    for name, description, _ in found:
        print(f"{name:<{width}}  {description}".rstrip())
    return 0
