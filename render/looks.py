"""Looks: what a material is made of, as the shader draws it. A look is a 3D colour field over
rest space plus a reflectance model; the shader (render.texture) evaluates it per sample at the
sample's rest position, so a crack face shows the inside of the material at that point.

    plain      the material's flat colour and interior colour (Style.material_colors), tinted per
               fragment: the default, and exactly the renderer as it was before looks
    wood       rings of earlywood (`color`) and latewood (`ring_color`) about the `axis` through
               `origin` (`ring_spacing`, `ring_contrast`, wobbling by `ring_noise`), grain streaks
               along the axis (`grain`, `grain_scale`), heartwood (`heart_color`) within
               `heart_radius` of the axis; splinters (pieces under `splinter_share` of the size of
               the material's largest piece) paler and lighter (`splinter_lighten`)
    steak      muscle red (`color`) with streaks along the fibres (`axis`, `streak`,
               `streak_scale`), torn fibre bundles on its crack faces, and pale fat (`fat_color`,
               glossier: `fat_specular`) where a rest-space field supplied with the frame is above
               `fat_threshold` (blended over +- `fat_softness`; app supplies the impurity image
               that weakens the steak: the same projection)
    gold       metal of Fresnel colour `color`: a GGX highlight of the key light and reflections of
               a sky (the style's background above a soft horizon, a bright region about the
               key light) and the ground, both blurred by `roughness` (render.microfacet)
    alloy      a redder gold with `speckle_color` (copper) speckles (`speckle`, `speckle_scale`)
    porcelain  glossy white glaze (`color`) on the outer faces (sharp white highlight, clear-coat
               reflection); crack faces show the matte body (`interior_color`)
    bread      golden-brown crust (`crust_color`) on the outer faces and within `crust_depth` of the
               rest bounds (`bounds_min`, `bounds_max`), pale crumb (`color`) with pores (`pores`,
               `pore_scale`) inside

Every kind but plain also has `specular`, `reflection` (how much of the environment it mirrors),
`tint` (how much its fragments' brightness varies) and `seed` (of its noise); the metals have
`roughness`, the others a Blinn-Phong `shininess`.

Pure numpy (app imports it to validate and record looks). For the kernels each material's look is
one f32 row (`pack`): a header (`kind`, `has_field`) then the kind's own parameters by name, at the
offsets LAYOUT[kind] gives (`tint` stays on the host)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

KINDS = ("plain", "wood", "steak", "gold", "alloy", "porcelain", "bread")
KIND_ID = {k: i for i, k in enumerate(KINDS)}

# Every look parameter: (default per kind; None = the kind does not use it). Colours are linear RGB.
_ALL = KINDS[1:]
PARAMS: dict[str, dict[str, object]] = {
    "color": {"wood": (0.62, 0.40, 0.20), "steak": (0.26, 0.022, 0.024), "gold": (1.0, 0.66, 0.20),
              "alloy": (0.96, 0.50, 0.22), "porcelain": (0.86, 0.87, 0.87), "bread": (0.80, 0.62, 0.36)},
    "ring_color": {"wood": (0.30, 0.15, 0.06)},
    "heart_color": {"wood": (0.42, 0.21, 0.08)},
    "fat_color": {"steak": (0.80, 0.74, 0.62)},
    "speckle_color": {"alloy": (0.85, 0.30, 0.14)},
    "interior_color": {"porcelain": (0.70, 0.69, 0.65)},
    "crust_color": {"bread": (0.40, 0.17, 0.04)},
    "axis": {"wood": (1.0, 0.0, 0.0), "steak": (1.0, 0.0, 0.0)},
    "origin": {"wood": None},  # None here: app fills in the centre of the material's rest bounds
    "ring_spacing": {"wood": 0.012},
    "ring_contrast": {"wood": 0.7},
    "ring_noise": {"wood": 0.35},
    "grain": {"wood": 0.35},
    "grain_scale": {"wood": 0.0015},
    "heart_radius": {"wood": 0.06},
    "splinter_share": {"wood": 0.15},
    "splinter_lighten": {"wood": 0.6},
    "streak": {"steak": 0.35},
    "streak_scale": {"steak": 0.003},
    "fat_threshold": {"steak": 0.5},
    "fat_softness": {"steak": 0.15},
    "fat_specular": {"steak": 0.45},
    "speckle": {"alloy": 0.12},
    "speckle_scale": {"alloy": 0.01},
    "crust_depth": {"bread": 0.012},
    "pores": {"bread": 0.5},
    "pore_scale": {"bread": 0.005},
    "bounds_min": {"bread": None},  # app: the material's rest bounds
    "bounds_max": {"bread": None},
    "specular": {"wood": 0.06, "steak": 0.25, "gold": 1.0, "alloy": 1.0, "porcelain": 0.9, "bread": 0.02},
    "shininess": {"wood": 24.0, "steak": 50.0, "porcelain": 200.0, "bread": 8.0},
    "roughness": {"gold": 0.25, "alloy": 0.32},
    "reflection": {"wood": 0.0, "steak": 0.0, "gold": 1.0, "alloy": 1.0, "porcelain": 1.0, "bread": 0.0},
    "tint": {k: 0.5 for k in _ALL},
    "seed": {k: 0 for k in _ALL},
}
# Parameters a kind had in earlier versions: render.json records of them still read (without them).
RETIRED: dict[str, tuple[str, ...]] = {"gold": ("shininess",), "alloy": ("shininess",)}  # metals: roughness now
COLOURS = tuple(k for k, v in PARAMS.items() if any(isinstance(d, tuple) and len(d) == 3 for d in v.values())
                and k not in ("axis", "origin", "bounds_min", "bounds_max"))
VECTORS = ("axis", "origin", "bounds_min", "bounds_max")
INTEGERS = ("seed",)


def keys_of(kind: str) -> tuple[str, ...]:
    """The parameters a kind uses, in PARAMS order."""
    return tuple(k for k, per in PARAMS.items() if kind in per)


def defaults(kind: str) -> dict:
    return {k: PARAMS[k][kind] for k in keys_of(kind)}


@dataclass(frozen=True)
class Look:
    """One material's look: `kind` and its parameters (missing ones take the kind's default).
    `params` is a plain dict, so a Look goes to and from render.json as {"kind", "params"}."""

    kind: str = "plain"
    params: dict = field(default_factory=dict, hash=False, compare=True)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"Look.kind = {self.kind!r}: expected one of {', '.join(KINDS)}")
        allowed = keys_of(self.kind)
        unknown = [k for k in self.params if k not in allowed]
        if unknown:
            raise ValueError(f"Look({self.kind}): unknown parameter {unknown[0]!r} (allowed: {', '.join(allowed)})")
        full = defaults(self.kind)
        full.update(self.params)
        for k, v in full.items():
            if v is None:
                continue
            if k in COLOURS or k in VECTORS:
                arr = np.asarray(v, dtype=float)
                if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                    raise ValueError(f"Look({self.kind}).{k} = {v}: expected 3 finite numbers")
                if k in COLOURS and not np.all((arr >= 0) & (arr <= 1)):
                    raise ValueError(f"Look({self.kind}).{k} = {v}: expected linear RGB values in [0, 1]")
                if k == "axis" and np.linalg.norm(arr) == 0:
                    raise ValueError(f"Look({self.kind}).axis = {v}: expected a nonzero vector")
                full[k] = tuple(float(x) for x in arr)
            elif k in INTEGERS:
                if int(v) != v or not 0 <= int(v) < 2**24:
                    raise ValueError(f"Look({self.kind}).{k} = {v}: expected an integer in [0, 2**24)")
                full[k] = int(v)
            else:
                if not math.isfinite(float(v)) or float(v) < 0:
                    raise ValueError(f"Look({self.kind}).{k} = {v}: expected a finite number >= 0")
                full[k] = float(v)
        object.__setattr__(self, "params", full)

    @property
    def plain(self) -> bool:
        return self.kind == "plain"

    def get(self, name: str):
        return self.params.get(name)

    def as_dict(self) -> dict:
        return {"kind": self.kind, "params": {k: list(v) if isinstance(v, tuple) else v for k, v in self.params.items()}}

    @staticmethod
    def from_dict(d) -> "Look":
        """A Look from its as_dict record; parameters a kind no longer has (RETIRED) are dropped, so
        the render.json of an earlier run still reads."""
        if isinstance(d, Look):
            return d
        kind = d.get("kind", "plain")
        params = {k: v for k, v in dict(d.get("params", {})).items() if k not in RETIRED.get(kind, ())}
        return Look(kind=kind, params=params)


# The row the kernels read (render.texture), one per material: f32[ROW_WIDTH]. The header is the
# same for every kind; after it come the kind's own parameters in PARAMS order, so each kind has
# its own layout and the shader reads a parameter by its name (LAYOUT[kind][name] is its offset).
HEADER = ("kind", "has_field")  # has_field: 1 when a rest-space field is supplied with the frame
HOST_ONLY = ("tint",)  # applied on the host, to the faces' colours (render.style.look_tints)
UNSET = {"origin": (0.0, 0.0, 0.0), "bounds_min": (-0.5, -0.5, -0.5), "bounds_max": (0.5, 0.5, 0.5)}


def width_of(name: str) -> int:
    """How many f32 slots parameter `name` takes in a row."""
    return 3 if name in COLOURS or name in VECTORS else 1


def packed_keys(kind: str) -> tuple[str, ...]:
    """The parameters of `kind` that its row carries, in row order (after the header)."""
    return tuple(k for k in keys_of(kind) if k not in HOST_ONLY)


def _layout(kind: str) -> dict[str, int]:
    at = {name: i for i, name in enumerate(HEADER)}
    end = len(HEADER)
    for name in packed_keys(kind):
        at[name] = end
        end += width_of(name)
    return at


LAYOUT: dict[str, dict[str, int]] = {kind: _layout(kind) for kind in KINDS}
ROW_WIDTH = max(len(HEADER) + sum(width_of(k) for k in packed_keys(kind)) for kind in KINDS)


def pack(looks, material: int, has_field: bool = False) -> np.ndarray:
    """f32[ROW_WIDTH] row of material `material`'s look (plain past the end of `looks`); slots
    past the end of its kind's layout are 0."""
    row = np.zeros(ROW_WIDTH, np.float64)
    look = looks[material] if material < len(looks) else Look()
    at = LAYOUT[look.kind]
    row[at["kind"]] = KIND_ID[look.kind]
    if look.plain:
        return row.astype(np.float32)
    for name in packed_keys(look.kind):
        value = look.params.get(name)
        if value is None:  # origin / bounds the caller did not fill in: the rest-space origin, a unit box
            value = UNSET[name]
        if name == "axis":
            value = np.asarray(value, float) / np.linalg.norm(value)
        row[at[name]:at[name] + width_of(name)] = value
    row[at["has_field"]] = 1.0 if has_field else 0.0
    return row.astype(np.float32)


def unpack(row: np.ndarray) -> tuple[str, dict]:
    """(kind, {name: value}) of a packed row: the numpy twin of the shader's reads (a 3-vector
    as a tuple, each as the f32 the shader sees, widened to float)."""
    kind = KINDS[int(row[0])]
    at = LAYOUT[kind]
    values = {}
    for name in HEADER[1:] + packed_keys(kind):
        got = row[at[name]:at[name] + width_of(name)].astype(float)
        values[name] = tuple(float(x) for x in got) if width_of(name) == 3 else float(got[0])
    return kind, values


def pack_all(looks, n_materials: int, field_materials=()) -> np.ndarray:
    """f32[max(n_materials, 1), ROW_WIDTH]."""
    return np.stack([pack(looks, m, m in field_materials) for m in range(max(n_materials, 1))])
