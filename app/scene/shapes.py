"""The shape keys of an [[objects]] table: which shape takes which key, each shape's defaults,
and the checks that span several keys (a tube's bore inside its radius, a simple outline).
Every problem is one line through app/scene/load.py's Reader, naming the key."""
from __future__ import annotations

import math

from fissure.app.scene.specs import ObjectSpec
from fissure.sim.keys import format_value

# defaults of the shape keys, per shape (docs/scenes.md lists them); callables see the values
# filled in so far, in this order
SHAPE_DEFAULTS = {
    "rounded_box": {"corner_radius": lambda v: 0.1 * min(v["size"])},
    "sphere": {"radius": 0.5},
    "cylinder": {"radius": 0.5, "height": 1.0, "axis": "y"},
    "tube": {"radius": 0.5, "inner_radius": lambda v: v["radius"] / 2, "height": 1.0, "axis": "y"},
    "disc": {"radius": 0.5, "height": 0.1, "corner_radius": lambda v: v["height"] / 4, "axis": "y"},
    "column": {"radius": 0.25, "height": 2.0, "flutes": 16,
               "flute_radius": lambda v: 0.5 * v["radius"] * math.sin(math.pi / max(v["flutes"], 1)), "axis": "y"},
    "ingot": {"bottom_size": (0.25, 0.08), "top_size": (0.22, 0.06), "height": 0.045, "corner_radius": 0.004,
              "axis": "y"},
    "extrusion": {"thickness": 0.1, "axis": "y"},
}


def _users(key: str) -> str:
    return " or ".join(format_value(s) for s, keys in ObjectSpec.KEYS_OF.items() if key in keys)


def reject_foreign_keys(r, table: dict, path: str, shape: str) -> None:
    """A shape key the object's shape does not take is an error naming the shapes that do."""
    for k in ObjectSpec.SHAPE_KEYS:
        if k in table and k not in ObjectSpec.KEYS_OF[shape]:
            r.fail(f"{path}.{k}", f"only for shape = {_users(k)} (this object is shape = {format_value(shape)})", table[k])


def fill_defaults(values: dict) -> None:
    """The shape's keys that the table left out get the shape's defaults."""
    for k, default in SHAPE_DEFAULTS.get(values["shape"], {}).items():
        if values[k] is None:
            values[k] = default(values) if callable(default) else default


def check_extrusion(r, table: dict, values: dict, path: str) -> None:
    given = [k for k in ("outline", "outline_image") if values[k] is not None]
    if len(given) != 1:
        r.fail(path, "an extrusion needs exactly one of outline (a list of [x, y] points) and outline_image "
               f"(a silhouette){' (it has both)' if len(given) == 2 else ''}")
    if values["outline_image"] is not None and values["width"] is None:
        r.fail(f"{path}.width", "missing (an outline_image needs the width of its silhouette, in m)")
    if values["outline"] is not None and "width" in table:
        r.fail(f"{path}.width", "only for outline_image (an outline's points are in m already)", table["width"])


def check_jitter(r, table: dict, obj: ObjectSpec, path: str) -> None:
    """Stuffed shapes and surfaces take less jitter than the box mesher's 0.3."""
    from fissure.sim.meshing.stuffing import MAX_JITTER

    if obj.generated and obj.shape != "box" and obj.jitter >= MAX_JITTER:
        r.fail(f"{path}.jitter", f"must be < {MAX_JITTER} for a {obj.kind} (more can fold its jittered tets)",
               table.get("jitter", obj.jitter))


def check_dimensions(r, table: dict, obj: ObjectSpec, path: str) -> None:
    """Keys that contradict each other (sim.meshing.sdf's `problems()` of the shape)."""
    from fissure.app.build.shapes import sdf_shape

    if obj.shape == "box" or obj.outline_image is not None:
        return  # a box has none; a silhouette is checked when its image is read
    for k, problem in sdf_shape(obj).problems():
        r.fail(f"{path}.{k}", problem, table.get(k, getattr(obj, k)))
