"""Frozen dataclasses for a scene file. Each field read from the file carries its rule (and the
misspellings it answers to) in its metadata; app/scene.py reads every table through these, so a
key's type, range, default and name live in one place. Vectors are tuples."""
from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from app import images
from app.errors import UserError
from render import looks
from sim.model import fibre_field, impurity, mesh, regions
from sim.fracture.settings import FractureSettings
from sim.model.material import Material
from sim.solver.settings import SolverSettings
from sim.terms import registry
from sim.terms.registry import GroundSettings, PieceContactSettings
from sim.keys import (
    Axis,
    Boolean,
    Choice,
    Integer,
    Invalid,
    Keyframes,
    Outline,
    Real,
    Text,
    Vector,
    file_keys,
    format_value,
    key,
    suggest,
)

FIBRE_FIELDS = fibre_field.FIELDS
PROJECTIONS = impurity.PROJECTIONS
PROCEDURALS = impurity.PROCEDURALS
CHANNELS = images.CHANNELS
REGION_SHAPES = regions.SHAPES
SHAPES = ("box", "rounded_box", "sphere", "cylinder", "tube", "disc", "column", "ingot", "extrusion")
CONSTRAINT_TYPES = ("fixed", "kinematic")
MESH_SUFFIXES = mesh.MESH_SUFFIXES
LOOK_KINDS = looks.KINDS
SURFACE_SUFFIXES = (".obj", ".ply", ".stl", ".glb")

Vec3 = tuple[float, float, float]

# Rules shared by the file, the presets and the CLI overrides ("validated with the same rules").
FRAMES = Integer(ge=1)
RES = Vector(2, Integer(ge=16))
SUPERSAMPLE = Integer(ge=1, le=4)
CELL_SIZE = Real(gt=0)
SHADOW_MAP = Integer(ge=64, le=8192)
SEED = Integer(ge=0)
_POSITIVE = Real(gt=0)
_VEC3 = Vector(3, Real())
_RGB = Vector(3, Real(ge=0, le=1))


_UNIT = Real(ge=0, le=1)
_LENGTH = Real(gt=0)


@dataclass(frozen=True, kw_only=True)
class LookSpec:
    """[materials.NAME.look]: how the renderer draws the material (render.looks); None = the
    kind's default (render.looks.PARAMS). `fat_source` is filled in by the loader: the (object,
    impurity layer) whose value is the steak's fat."""

    kind: str = key("plain", Choice(LOOK_KINDS), ("type", "look", "style"))
    color: Vec3 | None = key(None, _RGB, ("colour", "base_color"))
    ring_color: Vec3 | None = key(None, _RGB, ("ring_colour", "latewood_color"))
    heart_color: Vec3 | None = key(None, _RGB, ("heart_colour", "heartwood_color"))
    fat_color: Vec3 | None = key(None, _RGB, ("fat_colour",))
    speckle_color: Vec3 | None = key(None, _RGB, ("speckle_colour", "copper_color"))
    interior_color: Vec3 | None = key(None, _RGB, ("interior_colour", "body_color"))
    crust_color: Vec3 | None = key(None, _RGB, ("crust_colour",))
    axis: Vec3 | None = key(None, Vector(3, Real(), nonzero=True), ("direction", "fibre_axis", "fiber_axis"))
    origin: Vec3 | None = key(None, _VEC3, ("center", "centre", "pith"))
    ring_spacing: float | None = key(None, _LENGTH, ("ring_width", "rings"))
    ring_contrast: float | None = key(None, _UNIT)
    ring_noise: float | None = key(None, Real(ge=0, le=2), ("ring_wobble",))
    grain: float | None = key(None, _UNIT, ("grain_contrast", "streaks"))
    grain_scale: float | None = key(None, _LENGTH, ("grain_size",))
    heart_radius: float | None = key(None, _LENGTH, ("heartwood_radius",))
    streak: float | None = key(None, _UNIT, ("streaks_contrast", "fibre_contrast"))
    streak_scale: float | None = key(None, _LENGTH, ("streak_size", "fibre_size"))
    fat_layer: int | None = key(None, Integer(ge=-1), ("fat", "fat_impurity", "impurity"))
    fat_threshold: float | None = key(None, _UNIT)
    fat_softness: float | None = key(None, Real(ge=0, le=0.5))
    speckle: float | None = key(None, _UNIT, ("speckles", "speckle_density"))
    speckle_scale: float | None = key(None, _LENGTH, ("speckle_size",))
    crust_depth: float | None = key(None, _LENGTH, ("crust", "crust_thickness"))
    pores: float | None = key(None, _UNIT, ("porosity", "pore_size"))
    pore_scale: float | None = key(None, _LENGTH, ("pore_spacing",))
    bounds_min: Vec3 | None = key(None, _VEC3, ("min",))
    bounds_max: Vec3 | None = key(None, _VEC3, ("max",))
    specular: float | None = key(None, Real(ge=0, le=4), ("spec",))
    shininess: float | None = key(None, Real(gt=0, le=10000), ("gloss", "exponent"))
    reflection: float | None = key(None, Real(ge=0, le=2), ("reflectivity", "env"))
    tint: float | None = key(None, _UNIT, ("piece_tint", "fragment_tint"))
    seed: int | None = key(None, Integer(ge=0, le=2**24 - 1), ("noise_seed",))
    fat_source: tuple | None = None  # (object index, impurity layer index), set by the loader

    def params(self) -> dict:
        """The render.looks parameters given in the file (the rest take the kind's defaults)."""
        from render.looks import keys_of

        return {k: getattr(self, k) for k in keys_of(self.kind) if getattr(self, k) is not None}


@dataclass(frozen=True, kw_only=True)
class MaterialSpec(Material):
    """[materials.NAME]: the material's physics (its keys are sim.model.material.Material's and
    its tet terms', sim.terms.registry) and how it is drawn."""

    name: str
    color: Vec3 = key((0.75, 0.72, 0.68), _RGB, ("colour",), doc="RGB albedo of the outer surface",
                      range_text="each in [0, 1]")
    interior_color: Vec3 = key((0.85, 0.45, 0.35), _RGB, ("interior_colour", "crack_color"),
                               doc="RGB albedo of crack faces", range_text="each in [0, 1]")
    look: LookSpec | None = None  # the [materials.NAME.look] table


@dataclass(frozen=True, kw_only=True)
class FibreSpec:
    """objects.fibre: where the fibres of the object's tets point (rest space). `origin` is
    relative to the object's `center`."""

    field: str = key(rule=Choice(FIBRE_FIELDS), aliases=("type", "kind"))
    direction: Vec3 = key((1.0, 0.0, 0.0), Vector(3, Real(), nonzero=True), ("dir", "vector"))
    origin: Vec3 = key((0.0, 0.0, 0.0), _VEC3, ("center", "centre", "point"))
    axis: object = key((0.0, 1.0, 0.0), Axis())
    image: Path | None = key(None, Text(nonempty=True), ("file", "path", "texture"))  # absolute once loaded
    projection: str = key("planar", Choice(PROJECTIONS[:-1]), ("mapping", "project"))
    bounds_min: Vec3 | None = key(None, _VEC3, ("min",))
    bounds_max: Vec3 | None = key(None, _VEC3, ("max",))

    KEYS_OF = {"uniform": ("direction",), "radial": ("origin", "axis"), "circumferential": ("origin", "axis"),
               "mesh": (), "image": ("image", "projection", "axis", "bounds_min", "bounds_max")}


@dataclass(frozen=True, kw_only=True)
class RegionSpec:
    """[[objects.regions]]: a part of the object made of another material: the tets whose rest
    centroid lies inside (the last region that holds a tet wins). `center` is relative to the
    object's `center`."""

    material: str = key(rule=Text(nonempty=True))
    shape: str = key("box", Choice(REGION_SHAPES), ("type", "kind"))
    center: Vec3 = key((0.0, 0.0, 0.0), _VEC3, ("centre", "position", "offset"))
    size: Vec3 = key((1.0, 1.0, 1.0), Vector(3, _POSITIVE), ("extent", "dimensions"))
    radius: float = key(0.5, _POSITIVE, ("r",))
    axis: Vec3 = key((0.0, 1.0, 0.0), Vector(3, Real(), nonzero=True))
    height: float = key(math.inf, Real(gt=0, allow_inf=True), ("length",))

    KEYS_OF = {"box": ("center", "size"), "sphere": ("center", "radius"),
               "cylinder": ("center", "radius", "axis", "height")}


@dataclass(frozen=True, kw_only=True)
class ImpuritySpec:
    """[[objects.impurity]]: a layer of impurity over the object, from an image (or a stack of
    slices) projected onto it, or from a procedural field; where its value is 1 an edge's
    strength is multiplied by strength_scale and E by stiffness_scale, linearly in between.
    Positions (center, bounds) are relative to the object's `center`."""

    image: Path | None = key(None, Text(nonempty=True), ("file", "path", "texture", "map"))  # absolute once loaded
    slices: str | None = key(None, Text(nonempty=True), ("stack", "volume", "images"))
    procedural: str | None = key(None, Choice(PROCEDURALS), ("pattern", "generator"))
    projection: str = key("planar", Choice(PROJECTIONS), ("mapping", "project"))
    axis: object = key("y", Axis(), ("direction", "normal"))
    bounds_min: Vec3 | None = key(None, _VEC3, ("min",))
    bounds_max: Vec3 | None = key(None, _VEC3, ("max",))
    channel: str = key("luminance", Choice(CHANNELS))
    invert: bool = key(False, Boolean(), ("inverse", "negate"))
    gamma: float = key(1.0, _POSITIVE)
    strength_scale: float = key(1.0, _POSITIVE, ("strength_factor", "weakening"))
    stiffness_scale: float = key(1.0, _POSITIVE, ("stiffness_factor", "softening"))
    center: Vec3 = key((0.0, 0.0, 0.0), _VEC3, ("centre", "position", "offset"))
    width: float = key(0.1, _POSITIVE, ("sigma", "thickness"))
    scale: float = key(0.1, _POSITIVE, ("feature_size", "size", "frequency"))
    octaves: int = key(3, Integer(ge=1, le=8))
    seed_offset: int = key(0, Integer(ge=0), ("seed",))

    @property
    def source(self) -> str:
        """What the layer's values come from: "image", "slices" or the procedural's name."""
        return "image" if self.image is not None else "slices" if self.slices is not None else self.procedural

    KEYS_OF = {
        "image": ("image", "projection", "axis", "bounds_min", "bounds_max", "channel", "invert", "gamma"),
        "slices": ("slices", "projection", "axis", "bounds_min", "bounds_max", "channel", "invert", "gamma"),
        "gaussian_band": ("procedural", "center", "axis", "width"),
        "noise": ("procedural", "scale", "octaves", "seed_offset"),
    }
    SHARED = ("strength_scale", "stiffness_scale")


# tables nested in an [[objects]] table (read by app/scene.py, not plain keys)
OBJECT_TABLES = {"fibre": ("fiber", "fibres", "fibers", "grain"), "regions": ("region", "inclusions", "parts"),
                 "impurity": ("impurities", "flaws", "defects")}


@dataclass(frozen=True, kw_only=True)
class ObjectSpec:
    """[[objects]]: a generated shape (`shape`), a closed surface file meshed the same way
    (`surface`), or a tet mesh file (`mesh`), moved to `center`. The shape keys default to None
    here; app/scene_shapes.py fills in each shape's defaults (SHAPE_DEFAULTS)."""

    name: str = key("", Text(nonempty=True))
    material: str = key(rule=Text(nonempty=True))
    shape: str = key("box", Choice(SHAPES), ("type", "kind"))  # "" for a mesh or surface object
    size: Vec3 = key((1.0, 1.0, 1.0), Vector(3, _POSITIVE), ("extent", "dimensions"))
    radius: float | None = key(None, _POSITIVE, ("r", "outer_radius"))
    inner_radius: float | None = key(None, _POSITIVE, ("bore", "inner", "hole_radius"))
    height: float | None = key(None, _POSITIVE, ("length",))
    axis: object = key(None, Axis(), ("direction", "up"))
    corner_radius: float | None = key(None, _POSITIVE, ("edge_radius", "rounding", "fillet", "bevel"))
    bottom_size: tuple[float, float] | None = key(None, Vector(2, _POSITIVE), ("base_size", "bottom"))
    top_size: tuple[float, float] | None = key(None, Vector(2, _POSITIVE), ("top",))
    flutes: int | None = key(None, Integer(ge=0), ("grooves",))
    flute_radius: float | None = key(None, _POSITIVE, ("groove_radius",))
    outline: tuple | None = key(None, Outline(), ("polygon", "points", "profile"))
    outline_image: Path | None = key(None, Text(nonempty=True), ("silhouette", "image"))  # absolute once loaded
    width: float | None = key(None, _POSITIVE, ("image_width",))
    thickness: float | None = key(None, _POSITIVE, ("depth",))
    center: Vec3 = key((0.0, 0.0, 0.0), _VEC3, ("centre", "position", "translation", "offset"))
    cell_size: float = key(0.05, CELL_SIZE, ("h", "spacing", "resolution"))
    jitter: float = key(0.15, Real(ge=0, lt=0.3))
    mesh: Path | None = key(None, Text(), ("file", "path", "mesh_file"))  # absolute once loaded
    surface: Path | None = key(None, Text(), ("surface_file", "obj", "stl"))  # absolute once loaded
    scale: float = key(1.0, _POSITIVE)
    initial_velocity: Vec3 = key((0.0, 0.0, 0.0), _VEC3, ("velocity", "v0"))
    fibre: FibreSpec | None = None  # the [objects.fibre] table
    regions: tuple[RegionSpec, ...] = ()  # the [[objects.regions]] tables
    impurity: tuple[ImpuritySpec, ...] = ()  # the [[objects.impurity]] tables

    # the keys each shape takes besides center, cell_size, jitter (docs/scenes.md)
    KEYS_OF = {"box": ("size",), "rounded_box": ("size", "corner_radius"), "sphere": ("radius",),
               "cylinder": ("radius", "height", "axis"), "tube": ("radius", "inner_radius", "height", "axis"),
               "disc": ("radius", "height", "corner_radius", "axis"),
               "column": ("radius", "height", "flutes", "flute_radius", "axis"),
               "ingot": ("bottom_size", "top_size", "height", "corner_radius", "axis"),
               "extrusion": ("outline", "outline_image", "width", "thickness", "axis")}
    SHAPE_KEYS = ("size", "radius", "inner_radius", "height", "axis", "corner_radius", "bottom_size", "top_size",
                  "flutes", "flute_radius", "outline", "outline_image", "width", "thickness")

    @property
    def generated(self) -> bool:
        """Meshed by our tetrahedraliser (so `cell_size`/`jitter` apply), not read from a file:
        a shape or a surface."""
        return self.mesh is None

    @property
    def kind(self) -> str:
        """What the object is, in words: the shape's name, "surface" or "mesh"."""
        return "mesh" if self.mesh is not None else "surface" if self.surface is not None else self.shape


@dataclass(frozen=True, kw_only=True)
class ConstraintSpec:
    """[[constraints]]: the nodes whose rest position lies in [region_min, region_max] are held
    fixed, or moved rigidly - at `velocity`, turning at `angular_velocity` about the axis
    through `pivot` - until time `until` (then released)."""

    name: str = key("", Text(nonempty=True))
    type: str = key(rule=Choice(CONSTRAINT_TYPES), aliases=("kind",))
    region_min: Vec3 = key(rule=_VEC3, aliases=("min", "box_min", "lower"))
    region_max: Vec3 = key(rule=_VEC3, aliases=("max", "box_max", "upper"))
    velocity: Vec3 = key((0.0, 0.0, 0.0), _VEC3, ("speed", "v"))
    until: float = key(math.inf, Real(gt=0, allow_inf=True), ("release", "release_time", "t_release"))
    angular_velocity: Vec3 = key((0.0, 0.0, 0.0), _VEC3, ("omega", "spin", "angular_speed", "rotation_rate", "twist"))
    pivot: Vec3 | None = key(None, _VEC3, ("axis_point", "origin", "center", "centre"))  # None: the region's centre


@dataclass(frozen=True, kw_only=True)
class CameraSpec:
    position: Vec3 = key((0.0, 1.0, 3.0), _VEC3, ("eye", "pos", "origin"))
    target: Vec3 = key((0.0, 0.0, 0.0), _VEC3, ("look_at", "lookat", "center", "centre"))
    up: Vec3 = key((0.0, 1.0, 0.0), Vector(3, Real(), nonzero=True))
    fov: float = key(40.0, Real(gt=1, lt=179), ("fovy", "field_of_view"))


@dataclass(frozen=True, kw_only=True)
class LightSpec:
    direction: Vec3 = key((-0.4, 1.0, 0.6), Vector(3, Real(), nonzero=True), ("dir",))
    intensity: float = key(1.0, Real(ge=0), ("strength",))
    ambient: float = key(0.25, Real(ge=0, le=1))


@dataclass(frozen=True, kw_only=True)
class RenderSpec:
    res: tuple[int, int] = key((160, 120), RES, ("resolution", "size"))
    supersample: int = key(2, SUPERSAMPLE, ("ssaa", "samples", "antialias"))
    background_top: Vec3 = key((0.62, 0.70, 0.80), _RGB)
    background_bottom: Vec3 = key((0.92, 0.93, 0.95), _RGB)
    ground_color: Vec3 = key((0.55, 0.55, 0.52), _RGB, ("ground_colour", "floor_color"))
    shadow_map: int = key(1024, SHADOW_MAP, ("shadow_res", "shadow_map_size"))


@dataclass(frozen=True, kw_only=True)
class MeasureSpec:
    """[measure]: extra numbers for summary.json (app.bend)."""

    bend_axis: str = key("", Choice(("", "x", "y", "z")), ("bar_axis",))
    bend_end_length: float = key(0.05, _POSITIVE, ("end_length", "end_segment"))


@dataclass(frozen=True, kw_only=True)
class PresetSpec:
    """[presets.NAME]: overrides; None = leave the file's value."""

    name: str
    frames: int | None = key(None, FRAMES)
    res: tuple[int, int] | None = key(None, RES, ("resolution",))
    cell_size: float | None = key(None, CELL_SIZE, ("h", "spacing"))
    supersample: int | None = key(None, SUPERSAMPLE, ("ssaa",))
    shadow_map: int | None = key(None, SHADOW_MAP, ("shadow_res", "shadow_map_size"))
    fps: float | None = key(None, _POSITIVE, ("frame_rate", "framerate"))


@dataclass(frozen=True, kw_only=True)
class SceneSpec:
    """A whole validated scene. The [scene] table's keys are the fields with rules."""

    name: str = key("", Text(nonempty=True))
    description: str = key("", Text())
    source: Path
    seed: int = key(0, SEED, ("random_seed", "rng_seed"))
    fps: float = key(25.0, _POSITIVE, ("frame_rate", "framerate"))
    frames: int = key(24, FRAMES, ("n_frames", "num_frames", "frame_count"))
    checkpoint_every: int | None = key(None, Integer(ge=0), ("checkpoint_interval", "checkpoint"))
    dt: float = key(5e-3, _POSITIVE, ("timestep", "time_step"))
    gravity: Vec3 = key((0.0, -9.81, 0.0), _VEC3, ("g",))
    default_preset: str = key("", Text(), ("preset",))
    materials: dict[str, MaterialSpec] = field(hash=False)
    objects: tuple[ObjectSpec, ...]
    constraints: tuple[ConstraintSpec, ...]
    terms: dict = field(hash=False)  # registry name -> settings of the node and stencil terms (sim.terms.registry)
    solver: SolverSettings
    fracture: FractureSettings
    camera: CameraSpec
    light: LightSpec
    render: RenderSpec
    measure: MeasureSpec
    presets: dict[str, PresetSpec] = field(hash=False)
    preset: str = ""  # the preset applied by with_overrides ("" = none)

    @property
    def ground(self) -> GroundSettings:
        return self.terms["ground"]

    @property
    def colliders(self) -> tuple:
        return self.terms["colliders"]

    @property
    def contact(self) -> PieceContactSettings:
        return self.terms["pieces"]

    @property
    def substeps_per_frame(self) -> int:
        """Whole number of dt per frame; the loader has checked 1/(fps*dt) is an integer."""
        return round(1.0 / (self.fps * self.dt))

    def with_overrides(self, preset: str | None = None, frames=None, res=None, seed=None,
                       checkpoint_every=None) -> "SceneSpec":
        """File < preset < CLI. `preset` None -> default_preset ("" = none). `res` may be a
        (W, H) pair or a "WxH" string. Meant for a spec fresh from load_scene."""
        name = self.default_preset if preset is None else preset
        spec = self._apply_preset(name) if name else self
        render = spec.render
        if res is not None:
            render = dataclasses.replace(render, res=_cli_value("--res", res, RES))
        return dataclasses.replace(
            spec,
            frames=spec.frames if frames is None else _cli_value("--frames", frames, FRAMES),
            seed=spec.seed if seed is None else _cli_value("--seed", seed, SEED),
            checkpoint_every=(spec.checkpoint_every if checkpoint_every is None
                              else _cli_value("--checkpoint-every", checkpoint_every, Integer(ge=0))),
            render=render,
        )

    def _apply_preset(self, name: str) -> "SceneSpec":
        if name not in self.presets:
            have = suggest(name, self.presets, have="have") if self.presets else "it has none"
            raise UserError(f"--preset {name}: no such preset in {self.source.name} ({have})")
        p = self.presets[name]
        objects = tuple(
            dataclasses.replace(o, cell_size=p.cell_size) if p.cell_size is not None and o.generated else o
            for o in self.objects
        )
        render = dataclasses.replace(
            self.render,
            res=self.render.res if p.res is None else p.res,
            supersample=self.render.supersample if p.supersample is None else p.supersample,
            shadow_map=self.render.shadow_map if p.shadow_map is None else p.shadow_map,
        )
        frames = self.frames if p.frames is None else p.frames
        fps = self.fps if p.fps is None else p.fps
        return dataclasses.replace(self, frames=frames, fps=fps, objects=objects, render=render, preset=name)

    def to_dict(self, path=str) -> dict:
        """Plain JSON data (summary.json): vectors as lists, paths as `path(p)` (their text), an
        infinite `until` as null; adds `substeps_per_frame`."""
        out = _plain(self, path)
        terms = out.pop("terms")
        out.update({registry.entry(name).table: value for name, value in terms.items()})
        out["substeps_per_frame"] = self.substeps_per_frame
        return out


def parse_res(text: str) -> tuple[int, int]:
    """`--res 640x480` -> (640, 480), checked by the rule of render.res."""
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", str(text))
    if not match:
        raise UserError(f"--res {text}: expected WxH, e.g. 640x480")
    return _cli_value("--res", (int(match[1]), int(match[2])), RES)


def _cli_value(flag: str, value, rule):
    """A command-line override checked by the same rule as the file key it replaces."""
    if rule is RES and isinstance(value, str):
        return parse_res(value)
    try:
        return rule.check(value)
    except Invalid:
        if rule is RES:
            shown = "x".join(map(format_value, value)) if isinstance(value, (tuple, list)) else format_value(value)
            raise UserError(f"--res {shown}: expected WxH with W, H {rule.item.bounds()}, e.g. 640x480") from None
        raise UserError(f"{flag} {format_value(value)}: expected {rule.describe()}") from None


def _plain(value, path=str):
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name), path) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {k: _plain(v, path) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v, path) for v in value]
    if isinstance(value, Path):
        return path(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
