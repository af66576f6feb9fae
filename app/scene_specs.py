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

    kind: str = key("plain", Choice(LOOK_KINDS), ("type", "look", "style"),
            doc="the look: `wood` rings about an axis, grain streaks along it, darker heartwood near it; `steak` "
                "muscle red with streaks along the fibres and white fat where an impurity layer is 1; `gold` "
                "metal (tinted highlight, reflections of the sky/ground); `alloy` a redder gold with copper "
                "speckles; `porcelain` glossy white glaze, a matte body on the cracks; `bread` golden-brown "
                "crust, pale crumb with pores")
    color: Vec3 | None = key(None, _RGB, ("colour", "base_color"),
            doc="the base colour: wood's early wood, steak's muscle, a metal's reflectance at normal incidence, "
                "porcelain's glaze, bread's crumb")
    ring_color: Vec3 | None = key(None, _RGB, ("ring_colour", "latewood_color"),
            doc="`wood`: the latewood at the end of each ring")
    heart_color: Vec3 | None = key(None, _RGB, ("heart_colour", "heartwood_color"),
            doc="`wood`: the early wood near the axis (heartwood)")
    fat_color: Vec3 | None = key(None, _RGB, ("fat_colour",),
            doc="`steak`: the fat")
    speckle_color: Vec3 | None = key(None, _RGB, ("speckle_colour", "copper_color"),
            doc="`alloy`: the copper speckles")
    interior_color: Vec3 | None = key(None, _RGB, ("interior_colour", "body_color"),
            doc="`porcelain`: the unglazed body that crack faces show")
    crust_color: Vec3 | None = key(None, _RGB, ("crust_colour",),
            doc="`bread`: the crust")
    axis: Vec3 | None = key(None, Vector(3, Real(), nonzero=True), ("direction", "fibre_axis", "fiber_axis"),
            doc="`wood`: the log's axis (rings about it, grain along it); `steak`: the fibre direction (give the "
                "fibre table's direction)")
    origin: Vec3 | None = key(None, _VEC3, ("center", "centre", "pith"),
            doc="`wood`: a point on the log's axis (absolute rest coordinates, m); put it outside the object for "
                "flat-sawn boards",
            default_text="the centre of the material's rest bounding box")
    ring_spacing: float | None = key(None, _LENGTH, ("ring_width", "rings"),
            doc="`wood`: distance between rings (m)")
    ring_contrast: float | None = key(None, _UNIT,
            doc="`wood`: how far the latewood goes towards `ring_color`")
    ring_noise: float | None = key(None, Real(ge=0, le=2), ("ring_wobble",),
            doc="`wood`: how much the rings wobble, in ring spacings")
    grain: float | None = key(None, _UNIT, ("grain_contrast", "streaks"),
            doc="`wood`: contrast of the grain streaks along the axis")
    grain_scale: float | None = key(None, _LENGTH, ("grain_size",),
            doc="`wood`: width of the grain streaks across the axis (m; 60 times longer along it)")
    heart_radius: float | None = key(None, _LENGTH, ("heartwood_radius",),
            doc="`wood`: radius of the heartwood about the axis (m)")
    streak: float | None = key(None, _UNIT, ("streaks_contrast", "fibre_contrast"),
            doc="`steak`: contrast of the streaks along the fibres")
    streak_scale: float | None = key(None, _LENGTH, ("streak_size", "fibre_size"),
            doc="`steak`: width of a streak across the fibres (m)")
    fat_layer: int | None = key(None, Integer(ge=-1), ("fat", "fat_impurity", "impurity"),
            doc="`steak`: which `[[objects.impurity]]` layer of the first object made of this material (its "
                "`material` or a region's) is the fat: the same image, channel, projection, axis and bounds as "
                "the layer that weakens the steak, so cracks run through the fat you see; `-1`: no fat",
            default_text="`0` (the first layer, if the object has one; else no fat)")
    fat_threshold: float | None = key(None, _UNIT,
            doc="`steak`: the layer value where muscle turns to fat")
    fat_softness: float | None = key(None, Real(ge=0, le=0.5),
            doc="`steak`: half-width of the blend around `fat_threshold` (0: a hard edge)")
    speckle: float | None = key(None, _UNIT, ("speckles", "speckle_density"),
            doc="`alloy`: the share of cells of size `speckle_scale` that hold a speckle")
    speckle_scale: float | None = key(None, _LENGTH, ("speckle_size",),
            doc="`alloy`: cell size of the speckles (m)")
    crust_depth: float | None = key(None, _LENGTH, ("crust", "crust_thickness"),
            doc="`bread`: crust thickness (m): outer faces are crust, crack faces within this distance of the "
                "rest bounds (`bounds_min`, `bounds_max`) too")
    pores: float | None = key(None, _UNIT, ("porosity", "pore_size"),
            doc="`bread`: size of the pores in the crumb, relative to their spacing")
    pore_scale: float | None = key(None, _LENGTH, ("pore_spacing",),
            doc="`bread`: spacing of the pores (m)")
    bounds_min: Vec3 | None = key(None, _VEC3, ("min",),
            doc="`bread`: the low corner of the box the crust depth is measured from (absolute rest coordinates, "
                "m; a box-shaped loaf: its surface); give both or neither",
            default_text="the material's rest bounding box")
    bounds_max: Vec3 | None = key(None, _VEC3, ("max",),
            doc="`bread`: its high corner",
            default_text="the material's rest bounding box",
            range_text="> `bounds_min`")
    specular: float | None = key(None, Real(ge=0, le=4), ("spec",),
            doc="strength of the key light's highlight (for metals, times the Fresnel-tinted colour)")
    shininess: float | None = key(None, Real(gt=0, le=10000), ("gloss", "exponent"),
            doc="Blinn-Phong exponent: larger is a smaller, sharper highlight")
    reflection: float | None = key(None, Real(ge=0, le=2), ("reflectivity", "env"),
            doc="strength of the reflected environment (the sky gradient of `[render]` above the horizon, the "
                "ground below), times Fresnel")
    tint: float | None = key(None, _UNIT, ("piece_tint", "fragment_tint"),
            doc="how much fragments differ in brightness (1: within +-15 %), so pieces stay apart; no hue shift")
    seed: int | None = key(None, Integer(ge=0, le=2**24 - 1), ("noise_seed",),
            doc="the noise's seed (integer hashes: the same pattern on every run, independent of `scene.seed`)")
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

    field: str = key(rule=Choice(FIBRE_FIELDS), aliases=("type", "kind"),
            doc="`uniform`: one direction everywhere (a slab's or a steak's grain; a log's grain runs `uniform` "
                "along its axis); `radial`: away from an axis, across it (a log's rays); `circumferential`: "
                "around an axis (a log's rings); `mesh`: the `fibre` cell-data vector of each tet of the object's "
                "mesh file (only for mesh objects; a tet without it, or with a zero or non-finite vector, is an "
                "error); `image`: directions painted in an RGB image, read like a normal map (`direction = 2 rgb "
                "- 1`, red x, green y, blue z) and projected onto the object like an impurity image, so a steak's "
                "grain can swirl (a mid-grey pixel has no direction: an error where a tet samples one)")
    direction: Vec3 = key((1.0, 0.0, 0.0), Vector(3, Real(), nonzero=True), ("dir", "vector"),
            doc="`uniform` only: the fibre direction (normalised)")
    origin: Vec3 = key((0.0, 0.0, 0.0), _VEC3, ("center", "centre", "point"),
            doc="`radial`/`circumferential` only: a point on the axis, relative to the object's `center` (m)")
    axis: object = key((0.0, 1.0, 0.0), Axis(),
            doc="`radial`/`circumferential`: the axis direction; `image` with `projection = \"planar\"` or "
                "`\"cylindrical\"`: the projection's axis (as for impurity images)")
    image: Path | None = key(None, Text(nonempty=True), ("file", "path", "texture"),
            doc="`image` only: the direction image, path relative to the scene file",
            default_text="**required** for `image`",
            range_text="an image file")  # absolute once loaded
    projection: str = key("planar", Choice(PROJECTIONS[:-1]), ("mapping", "project"),
            doc="`image` only: how the image is laid onto the object (see `[[objects.impurity]]`)")
    bounds_min: Vec3 | None = key(None, _VEC3, ("min",),
            doc="`image` only: the low corner of the box the image is projected onto, relative to the object's "
                "`center` (m); give both or neither",
            default_text="the object's bounding box")
    bounds_max: Vec3 | None = key(None, _VEC3, ("max",),
            doc="`image` only: its high corner",
            default_text="the object's bounding box",
            range_text="> `bounds_min`")

    KEYS_OF = {"uniform": ("direction",), "radial": ("origin", "axis"), "circumferential": ("origin", "axis"),
               "mesh": (), "image": ("image", "projection", "axis", "bounds_min", "bounds_max")}


@dataclass(frozen=True, kw_only=True)
class RegionSpec:
    """[[objects.regions]]: a part of the object made of another material: the tets whose rest
    centroid lies inside (the last region that holds a tet wins). `center` is relative to the
    object's `center`."""

    material: str = key(rule=Text(nonempty=True),
            doc="what the region is made of",
            range_text="a `[materials.*]` name")
    shape: str = key("box", Choice(REGION_SHAPES), ("type", "kind"),
            doc="the region's shape")
    center: Vec3 = key((0.0, 0.0, 0.0), _VEC3, ("centre", "position", "offset"),
            doc="its centre, relative to the object's `center` (m)")
    size: Vec3 = key((1.0, 1.0, 1.0), Vector(3, _POSITIVE), ("extent", "dimensions"),
            doc="`box` only: extents along x, y, z (m)")
    radius: float = key(0.5, _POSITIVE, ("r",),
            doc="`sphere`, `cylinder` only (m)")
    axis: Vec3 = key((0.0, 1.0, 0.0), Vector(3, Real(), nonzero=True),
            doc="`cylinder` only: its axis")
    height: float = key(math.inf, Real(gt=0, allow_inf=True), ("length",),
            doc="`cylinder` only: its length along the axis, centred on `center` (m)")

    KEYS_OF = {"box": ("center", "size"), "sphere": ("center", "radius"),
               "cylinder": ("center", "radius", "axis", "height")}


@dataclass(frozen=True, kw_only=True)
class ImpuritySpec:
    """[[objects.impurity]]: a layer of impurity over the object, from an image (or a stack of
    slices) projected onto it, or from a procedural field; where its value is 1 an edge's
    strength is multiplied by strength_scale and E by stiffness_scale, linearly in between.
    Positions (center, bounds) are relative to the object's `center`."""

    image: Path | None = key(None, Text(nonempty=True), ("file", "path", "texture", "map"),
            doc="the impurity image, path relative to the scene file: 8- or 16-bit greyscale (full precision), "
                "RGB or RGBA (choose with `channel`), PNG, JPEG, TIFF, BMP; at most 16384 pixels on a side",
            range_text="an image file")  # absolute once loaded
    slices: str | None = key(None, Text(nonempty=True), ("stack", "volume", "images"),
            doc="a stack of equally spaced slice images along `axis` (CT-like impurities through the whole body): "
                "every image in the folder, or the files the glob matches (`\"ct/slice_*.png\"`), in natural order "
                "of their names, all of one size; needs `projection = \"volume\"`",
            range_text="a folder or a glob")
    procedural: str | None = key(None, Choice(PROCEDURALS), ("pattern", "generator"),
            doc="a procedural field: `gaussian_band`, `exp(-d^2 / (2 width^2))` with d the distance from the "
                "plane through `center` across `axis`; `noise`, seeded fractal value noise in [0, 1] of feature "
                "size `scale`")
    projection: str = key("planar", Choice(PROJECTIONS), ("mapping", "project"),
            doc="images only. `planar` along `axis`: along `y` a top view (image columns along +x, rows along "
                "+z), along `z` a front view (columns +x, rows running down -y), along `x` a side view (columns "
                "+z, rows down -y); `cylindrical` around `axis` (columns: the angle, rows: the height, top at the "
                "+axis end); `spherical` (columns: longitude, rows: polar angle from +y); `triplanar` (the three "
                "planar views blended by position); `volume` (the `slices`, sampled trilinearly)")
    axis: object = key("y", Axis(), ("direction", "normal"),
            doc="the projection axis (`planar`, `cylindrical`, `volume`), or the direction across a "
                "`gaussian_band`")
    bounds_min: Vec3 | None = key(None, _VEC3, ("min",),
            doc="images only: the low corner of the box the image is projected onto, relative to the object's "
                "`center` (m); give both or neither",
            default_text="the object's bounding box")
    bounds_max: Vec3 | None = key(None, _VEC3, ("max",),
            doc="images only: its high corner",
            default_text="the object's bounding box",
            range_text="> `bounds_min`")
    channel: str = key("luminance", Choice(CHANNELS),
            doc="images only: which channel holds the impurity (`luminance` = Rec. 709 weights of the encoded "
                "values; a greyscale image has only `luminance`)")
    invert: bool = key(False, Boolean(), ("inverse", "negate"),
            doc="images only: use 1 - value (paint the strong parts instead)")
    gamma: float = key(1.0, _POSITIVE,
            doc="images only: use value^gamma (after `invert`)")
    strength_scale: float = key(1.0, _POSITIVE, ("strength_factor", "weakening"),
            doc="the strength factor where the value is 1 (0.2: a fifth of the strength)")
    stiffness_scale: float = key(1.0, _POSITIVE, ("stiffness_factor", "softening"),
            doc="the factor on Young's modulus where the value is 1 (fat is softer than muscle)")
    center: Vec3 = key((0.0, 0.0, 0.0), _VEC3, ("centre", "position", "offset"),
            doc="`gaussian_band` only: a point on the band's middle plane, relative to the object's `center` (m)")
    width: float = key(0.1, _POSITIVE, ("sigma", "thickness"),
            doc="`gaussian_band` only: the band's standard deviation (m)")
    scale: float = key(0.1, _POSITIVE, ("feature_size", "size", "frequency"),
            doc="`noise` only: the feature size of the first octave (m)")
    octaves: int = key(3, Integer(ge=1, le=8),
            doc="`noise` only: octaves, each half the size and amplitude of the last")
    seed_offset: int = key(0, Integer(ge=0), ("seed",),
            doc="`noise` only: added to the scene's seed (and the object's index), for several independent noise "
                "layers")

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

    name: str = key("", Text(nonempty=True),
            doc="name in outputs",
            default_text="`\"object<i>\"` (i = 0, 1, ...)",
            range_text="non-empty, unique")
    material: str = key(rule=Text(nonempty=True),
            doc="what the object is made of",
            range_text="a `[materials.*]` name")
    shape: str = key("box", Choice(SHAPES), ("type", "kind"),
            doc="generated shape (see [Shapes](#shapes) for the keys each takes)")  # "" for a mesh or surface object
    size: Vec3 = key((1.0, 1.0, 1.0), Vector(3, _POSITIVE), ("extent", "dimensions"),
            doc="`box`, `rounded_box`: extents along x, y, z (m)")
    radius: float | None = key(None, _POSITIVE, ("r", "outer_radius"),
            doc="`sphere`, `cylinder`, `tube` (outer), `disc`, `column` (m)",
            default_text="`0.5` (`column`: `0.25`)")
    inner_radius: float | None = key(None, _POSITIVE, ("bore", "inner", "hole_radius"),
            doc="`tube`: radius of the bore (m)",
            default_text="half the `radius`",
            range_text="> 0, < `radius`")
    height: float | None = key(None, _POSITIVE, ("length",),
            doc="`cylinder`, `tube`, `disc`, `column`, `ingot`: length along `axis` (m)",
            default_text="`1.0` (`disc`: `0.1`, `column`: `2.0`, `ingot`: `0.045`)")
    axis: object = key(None, Axis(), ("direction", "up"),
            doc="`cylinder`, `tube`, `disc`, `column`, `ingot`, `extrusion`: the direction of the shape's height "
                "(see [Shapes](#shapes) for how an outline lies)",
            default_text="`\"y\"`")
    corner_radius: float | None = key(None, _POSITIVE, ("edge_radius", "rounding", "fillet", "bevel"),
            doc="`rounded_box`: radius of its edges and corners; `disc`: of its rim; `ingot`: of all its edges "
                "and corners (m)",
            default_text="`rounded_box`: a tenth of the smallest `size`; `disc`: a quarter of `height`; `ingot`: `0.004`",
            range_text="> 0; at most half the smallest `size` (`rounded_box`), the smaller of `radius` and `height`/2 "
                       "(`disc`)")
    bottom_size: tuple[float, float] | None = key(None, Vector(2, _POSITIVE), ("base_size", "bottom"),
            doc="`ingot`: the bottom face's extents across the axis (x and z for `axis = \"y\"`), before rounding "
                "(m)",
            default_text="`[0.25, 0.08]`")
    top_size: tuple[float, float] | None = key(None, Vector(2, _POSITIVE), ("top",),
            doc="`ingot`: the top face's extents (m)",
            default_text="`[0.22, 0.06]`")
    flutes: int | None = key(None, Integer(ge=0), ("grooves",),
            doc="`column`: the number of grooves along it (0: a plain cylinder)",
            default_text="`16`")
    flute_radius: float | None = key(None, _POSITIVE, ("groove_radius",),
            doc="`column`: the radius of each semicircular groove, centred on the column's surface (m)",
            default_text="`radius * sin(pi / flutes) / 2`",
            range_text="> 0, < `radius * sin(pi / flutes)`")
    outline: tuple | None = key(None, Outline(), ("polygon", "points", "profile"),
            doc="`extrusion`: the outline, in m, relative to `center` (closed: the last point joins the first); "
                "give `outline` or `outline_image`",
            range_text="at least 3 points, a simple polygon (no edges crossing or touching)")
    outline_image: Path | None = key(None, Text(nonempty=True), ("silhouette", "image"),
            doc="`extrusion`: an image whose silhouette is the outline (a steak's shape), path relative to the "
                "scene file: its opaque pixels where it has transparency, else its pixels darker than mid-grey; "
                "holes are kept, specks under 1/1000 of the largest piece dropped; traced to within half a pixel",
            range_text="an image file")  # absolute once loaded
    width: float | None = key(None, _POSITIVE, ("image_width",),
            doc="`extrusion` from an image: the silhouette's width along the image's columns (m); its height "
                "follows the image",
            default_text="**required** with `outline_image`")
    thickness: float | None = key(None, _POSITIVE, ("depth",),
            doc="`extrusion`: the length along `axis` (m)",
            default_text="`0.1`")
    center: Vec3 = key((0.0, 0.0, 0.0), _VEC3, ("centre", "position", "translation", "offset"),
            doc="the shape's centre (an extrusion: the centre of its outline's bounding box from an image, the "
                "origin of its `outline` points), or the translation applied to a surface or a mesh (m)")
    cell_size: float = key(0.05, CELL_SIZE, ("h", "spacing", "resolution"),
            doc="lattice spacing of the mesher (m); presets may override it")
    jitter: float = key(0.15, Real(ge=0, lt=0.3),
            doc="random displacement of interior vertices, as a fraction of `cell_size` (0.15 keeps every "
                "dihedral angle within 10.7..164.8 degrees; more makes slivers: 13 degrees at 0.2, 3 at 0.25)",
            range_text="[0, 0.3); [0, 0.25) but for a box")
    mesh: Path | None = key(None, Text(), ("file", "path", "mesh_file"),
            doc="tet mesh, path relative to the scene file",
            default_text="`\"\"` (none)",
            range_text="an existing `.msh`, `.vtu` or `.vtk` file")  # absolute once loaded
    surface: Path | None = key(None, Text(), ("surface_file", "obj", "stl"),
            doc="a closed surface, path relative to the scene file, meshed like a shape; scaled by `scale`, then "
                "moved by `center`",
            default_text="`\"\"` (none)",
            range_text="an existing `.obj`, `.ply`, `.stl` or `.glb` file")  # absolute once loaded
    scale: float = key(1.0, _POSITIVE,
            doc="uniform scale of a surface or a mesh (applied before `center`)")
    initial_velocity: Vec3 = key((0.0, 0.0, 0.0), _VEC3, ("velocity", "v0"),
            doc="velocity of every node at t = 0 (m/s)")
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

    name: str = key("", Text(nonempty=True),
            doc="name in messages",
            default_text="`\"constraint<i>\"`",
            range_text="non-empty, unique")
    type: str = key(rule=Choice(CONSTRAINT_TYPES), aliases=("kind",),
            doc="fixed: held at rest; kinematic: moved rigidly at `velocity`, turning at `angular_velocity`")
    region_min: Vec3 = key(rule=_VEC3, aliases=("min", "box_min", "lower"),
            doc="lower corner of the region (m)")
    region_max: Vec3 = key(rule=_VEC3, aliases=("max", "box_max", "upper"),
            doc="upper corner of the region (m)",
            range_text="> `region_min` in every component")
    velocity: Vec3 = key((0.0, 0.0, 0.0), _VEC3, ("speed", "v"),
            doc="kinematic only (an error on a fixed constraint): prescribed velocity (m/s)")
    until: float = key(math.inf, Real(gt=0, allow_inf=True), ("release", "release_time", "t_release"),
            doc="kinematic only: time (s) after which the nodes are released and move freely")
    angular_velocity: Vec3 = key((0.0, 0.0, 0.0), _VEC3, ("omega", "spin", "angular_speed", "rotation_rate", "twist"),
            doc="kinematic only: the nodes also turn at this rate (rad/s) about the axis along it (right-handed) "
                "through `pivot`, which moves with `velocity`: a node with rest position X is at `pivot + "
                "velocity t + R(angular_velocity t) (X - pivot)` (R: the rotation by |angular_velocity| t), "
                "exactly, every step; released at `until`, it leaves with that motion's velocity `velocity + "
                "angular_velocity x (x - pivot - velocity t)`")
    pivot: Vec3 | None = key(None, _VEC3, ("axis_point", "origin", "center", "centre"),
            doc="kinematic only: a point (m) on the rotation's axis at t = 0",
            default_text="the centre of the region")  # None: the region's centre


@dataclass(frozen=True, kw_only=True)
class CameraSpec:
    position: Vec3 = key((0.0, 1.0, 3.0), _VEC3, ("eye", "pos", "origin"),
            doc="eye position (m)")
    target: Vec3 = key((0.0, 0.0, 0.0), _VEC3, ("look_at", "lookat", "center", "centre"),
            doc="point looked at (m)",
            range_text="!= `position`")
    up: Vec3 = key((0.0, 1.0, 0.0), Vector(3, Real(), nonzero=True),
            doc="up direction of the image",
            range_text="nonzero, not parallel to `target - position`")
    fov: float = key(40.0, Real(gt=1, lt=179), ("fovy", "field_of_view"),
            doc="vertical field of view (degrees)")


@dataclass(frozen=True, kw_only=True)
class LightSpec:
    direction: Vec3 = key((-0.4, 1.0, 0.6), Vector(3, Real(), nonzero=True), ("dir",),
            doc="direction **towards** the key light (normalised by the renderer)")
    intensity: float = key(1.0, Real(ge=0), ("strength",),
            doc="key light intensity")
    ambient: float = key(0.25, Real(ge=0, le=1),
            doc="ambient light level")


@dataclass(frozen=True, kw_only=True)
class RenderSpec:
    res: tuple[int, int] = key((160, 120), RES, ("resolution", "size"),
            doc="output width, height (pixels); `--res WxH` overrides")
    supersample: int = key(2, SUPERSAMPLE, ("ssaa", "samples", "antialias"),
            doc="samples per pixel along each axis (2 = 2x2)")
    background_top: Vec3 = key((0.62, 0.70, 0.80), _RGB,
            doc="RGB of the background at the top of the image")
    background_bottom: Vec3 = key((0.92, 0.93, 0.95), _RGB,
            doc="RGB of the background at the bottom")
    ground_color: Vec3 = key((0.55, 0.55, 0.52), _RGB, ("ground_colour", "floor_color"),
            doc="RGB albedo of the ground plane")
    shadow_map: int = key(1024, SHADOW_MAP, ("shadow_res", "shadow_map_size"),
            doc="shadow map resolution (texels per side)")


@dataclass(frozen=True, kw_only=True)
class MeasureSpec:
    """[measure]: extra numbers for summary.json (app.bend)."""

    bend_axis: str = key("", Choice(("", "x", "y", "z")), ("bar_axis",),
            doc="the rest-space axis a bar lies along: measure its **bend angle**, the angle (degrees) between "
                "the current axes of its two end segments, each the best-fitting rotation (least squares, Kabsch) "
                "of its nodes from rest to now applied to the axis: 0 for a straight bar however it is moved, 90 "
                "for an L. `summary.json` gets `per_frame[].bend_angle` and, for the **first crack** (the first "
                "time step after which a face of the mesh has separated: three broken edges or a failed tet, not "
                "merely a broken edge), `bend_angle_at_first_crack`, `first_crack_step`, `first_crack_time` (null "
                "if nothing separated)",
            default_text="`\"\"` (none)")
    bend_end_length: float = key(0.05, _POSITIVE, ("end_length", "end_segment"),
            doc="the end segments: the nodes whose rest coordinate along `bend_axis` lies within this of the "
                "lowest or the highest (m); each needs 3 nodes or more and they must not overlap (one line naming "
                "the key otherwise)")


@dataclass(frozen=True, kw_only=True)
class PresetSpec:
    """[presets.NAME]: overrides; None = leave the file's value."""

    name: str
    frames: int | None = key(None, FRAMES,
            doc="replaces `scene.frames`",
            default_text="(file's)")
    res: tuple[int, int] | None = key(None, RES, ("resolution",),
            doc="replaces `render.res`",
            default_text="(file's)")
    cell_size: float | None = key(None, CELL_SIZE, ("h", "spacing"),
            doc="replaces `cell_size` of every generated (shape) object; mesh objects are unchanged",
            default_text="(file's)")
    supersample: int | None = key(None, SUPERSAMPLE, ("ssaa",),
            doc="replaces `render.supersample`",
            default_text="(file's)")
    shadow_map: int | None = key(None, SHADOW_MAP, ("shadow_res", "shadow_map_size"),
            doc="replaces `render.shadow_map`",
            default_text="(file's)")
    fps: float | None = key(None, _POSITIVE, ("frame_rate", "framerate"),
            doc="replaces `scene.fps`: fewer frames per second put more motion into each frame (a `golden` preset "
                "whose first frames show the tear); an error names `presets.NAME.fps`",
            default_text="(file's)",
            range_text="> 0; `scene.dt` must divide `1/fps` into whole substeps")


@dataclass(frozen=True, kw_only=True)
class SceneSpec:
    """A whole validated scene. The [scene] table's keys are the fields with rules."""

    name: str = key("", Text(nonempty=True),
            doc="name used in outputs (`out/NAME`) and in summary.json",
            default_text="the file's stem")
    description: str = key("", Text(),
            doc="one line shown by `fissure scenes`")
    source: Path
    seed: int = key(0, SEED, ("random_seed", "rng_seed"),
            doc="the one seed of every random draw (per-edge strengths, mesh jitter); `--seed` overrides")
    fps: float = key(25.0, _POSITIVE, ("frame_rate", "framerate"),
            doc="frames per second of the output sequence (1/s)")
    frames: int = key(24, FRAMES, ("n_frames", "num_frames", "frame_count"),
            doc="number of frames to simulate and render")
    checkpoint_every: int | None = key(None, Integer(ge=0), ("checkpoint_interval", "checkpoint"),
            doc="write `checkpoint.npz` (what `fissure run --resume` continues from) after every this many "
                "frames; `0`: never. `--checkpoint-every` overrides",
            default_text="each frame while that costs under 5 % of the run")
    dt: float = key(5e-3, _POSITIVE, ("timestep", "time_step"),
            doc="simulation time step (s). `1/(fps*dt)` must be a whole number (within 1e-6 relative): the "
                "substeps per frame")
    gravity: Vec3 = key((0.0, -9.81, 0.0), _VEC3, ("g",),
            doc="gravitational acceleration (m/s²); +y is up")
    default_preset: str = key("", Text(), ("preset",),
            doc="preset applied when `--preset` is not given; must name a preset whenever the file has presets, "
                "`\"\"` when it has none",
            default_text="`\"quick\"` if a `[presets.quick]` exists, else `\"\"`",
            range_text="a `[presets.*]` name")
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
