"""[[objects]] and the tables nested in one: fibre, regions, impurity layers."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from fissure.app.build import images
from fissure.app.scene.values import CELL_SIZE, POSITIVE, VEC3, Vec3
from fissure.sim.keys import Axis, Boolean, Choice, Integer, Outline, Real, Text, Vector, key
from fissure.sim.model import fibre_field, impurity, mesh, regions

FIBRE_FIELDS = fibre_field.FIELDS
PROJECTIONS = impurity.PROJECTIONS
PROCEDURALS = impurity.PROCEDURALS
CHANNELS = images.CHANNELS
REGION_SHAPES = regions.SHAPES
SHAPES = ("box", "rounded_box", "sphere", "cylinder", "tube", "disc", "column", "ingot", "extrusion")
MESH_SUFFIXES = mesh.MESH_SUFFIXES
SURFACE_SUFFIXES = (".obj", ".ply", ".stl", ".glb")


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
    origin: Vec3 = key((0.0, 0.0, 0.0), VEC3, ("center", "centre", "point"),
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
    bounds_min: Vec3 | None = key(None, VEC3, ("min",),
            doc="`image` only: the low corner of the box the image is projected onto, relative to the object's "
                "`center` (m); give both or neither",
            default_text="the object's bounding box")
    bounds_max: Vec3 | None = key(None, VEC3, ("max",),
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
    center: Vec3 = key((0.0, 0.0, 0.0), VEC3, ("centre", "position", "offset"),
            doc="its centre, relative to the object's `center` (m)")
    size: Vec3 = key((1.0, 1.0, 1.0), Vector(3, POSITIVE), ("extent", "dimensions"),
            doc="`box` only: extents along x, y, z (m)")
    radius: float = key(0.5, POSITIVE, ("r",),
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
    bounds_min: Vec3 | None = key(None, VEC3, ("min",),
            doc="images only: the low corner of the box the image is projected onto, relative to the object's "
                "`center` (m); give both or neither",
            default_text="the object's bounding box")
    bounds_max: Vec3 | None = key(None, VEC3, ("max",),
            doc="images only: its high corner",
            default_text="the object's bounding box",
            range_text="> `bounds_min`")
    channel: str = key("luminance", Choice(CHANNELS),
            doc="images only: which channel holds the impurity (`luminance` = Rec. 709 weights of the encoded "
                "values; a greyscale image has only `luminance`)")
    invert: bool = key(False, Boolean(), ("inverse", "negate"),
            doc="images only: use 1 - value (paint the strong parts instead)")
    gamma: float = key(1.0, POSITIVE,
            doc="images only: use value^gamma (after `invert`)")
    strength_scale: float = key(1.0, POSITIVE, ("strength_factor", "weakening"),
            doc="the strength factor where the value is 1 (0.2: a fifth of the strength)")
    stiffness_scale: float = key(1.0, POSITIVE, ("stiffness_factor", "softening"),
            doc="the factor on Young's modulus where the value is 1 (fat is softer than muscle)")
    center: Vec3 = key((0.0, 0.0, 0.0), VEC3, ("centre", "position", "offset"),
            doc="`gaussian_band` only: a point on the band's middle plane, relative to the object's `center` (m)")
    width: float = key(0.1, POSITIVE, ("sigma", "thickness"),
            doc="`gaussian_band` only: the band's standard deviation (m)")
    scale: float = key(0.1, POSITIVE, ("feature_size", "size", "frequency"),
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


# tables nested in an [[objects]] table (read by app/scene/load.py, not plain keys)
OBJECT_TABLES = {"fibre": ("fiber", "fibres", "fibers", "grain"), "regions": ("region", "inclusions", "parts"),
                 "impurity": ("impurities", "flaws", "defects")}


@dataclass(frozen=True, kw_only=True)
class ObjectSpec:
    """[[objects]]: a generated shape (`shape`), a closed surface file meshed the same way
    (`surface`), or a tet mesh file (`mesh`), moved to `center`. The shape keys default to None
    here; app/scene/shapes.py fills in each shape's defaults (SHAPE_DEFAULTS)."""

    name: str = key("", Text(nonempty=True),
            doc="name in outputs",
            default_text="`\"object<i>\"` (i = 0, 1, ...)",
            range_text="non-empty, unique")
    material: str = key(rule=Text(nonempty=True),
            doc="what the object is made of",
            range_text="a `[materials.*]` name")
    shape: str = key("box", Choice(SHAPES), ("type", "kind"),
            doc="generated shape (see [Shapes](#shapes) for the keys each takes)")  # "" for a mesh or surface object
    size: Vec3 = key((1.0, 1.0, 1.0), Vector(3, POSITIVE), ("extent", "dimensions"),
            doc="`box`, `rounded_box`: extents along x, y, z (m)")
    radius: float | None = key(None, POSITIVE, ("r", "outer_radius"),
            doc="`sphere`, `cylinder`, `tube` (outer), `disc`, `column` (m)",
            default_text="`0.5` (`column`: `0.25`)")
    inner_radius: float | None = key(None, POSITIVE, ("bore", "inner", "hole_radius"),
            doc="`tube`: radius of the bore (m)",
            default_text="half the `radius`",
            range_text="> 0, < `radius`")
    height: float | None = key(None, POSITIVE, ("length",),
            doc="`cylinder`, `tube`, `disc`, `column`, `ingot`: length along `axis` (m)",
            default_text="`1.0` (`disc`: `0.1`, `column`: `2.0`, `ingot`: `0.045`)")
    axis: object = key(None, Axis(), ("direction", "up"),
            doc="`cylinder`, `tube`, `disc`, `column`, `ingot`, `extrusion`: the direction of the shape's height "
                "(see [Shapes](#shapes) for how an outline lies)",
            default_text="`\"y\"`")
    corner_radius: float | None = key(None, POSITIVE, ("edge_radius", "rounding", "fillet", "bevel"),
            doc="`rounded_box`: radius of its edges and corners; `disc`: of its rim; `ingot`: of all its edges "
                "and corners (m)",
            default_text="`rounded_box`: a tenth of the smallest `size`; `disc`: a quarter of `height`; `ingot`: `0.004`",
            range_text="> 0; at most half the smallest `size` (`rounded_box`), the smaller of `radius` and `height`/2 "
                       "(`disc`)")
    bottom_size: tuple[float, float] | None = key(None, Vector(2, POSITIVE), ("base_size", "bottom"),
            doc="`ingot`: the bottom face's extents across the axis (x and z for `axis = \"y\"`), before rounding "
                "(m)",
            default_text="`[0.25, 0.08]`")
    top_size: tuple[float, float] | None = key(None, Vector(2, POSITIVE), ("top",),
            doc="`ingot`: the top face's extents (m)",
            default_text="`[0.22, 0.06]`")
    flutes: int | None = key(None, Integer(ge=0), ("grooves",),
            doc="`column`: the number of grooves along it (0: a plain cylinder)",
            default_text="`16`")
    flute_radius: float | None = key(None, POSITIVE, ("groove_radius",),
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
    width: float | None = key(None, POSITIVE, ("image_width",),
            doc="`extrusion` from an image: the silhouette's width along the image's columns (m); its height "
                "follows the image",
            default_text="**required** with `outline_image`")
    thickness: float | None = key(None, POSITIVE, ("depth",),
            doc="`extrusion`: the length along `axis` (m)",
            default_text="`0.1`")
    center: Vec3 = key((0.0, 0.0, 0.0), VEC3, ("centre", "position", "translation", "offset"),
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
    scale: float = key(1.0, POSITIVE,
            doc="uniform scale of a surface or a mesh (applied before `center`)")
    initial_velocity: Vec3 = key((0.0, 0.0, 0.0), VEC3, ("velocity", "v0"),
            doc="velocity of every node at t = 0 (m/s)")
    initial_angular_velocity: Vec3 = key((0.0, 0.0, 0.0), VEC3, ("angular_velocity", "omega0", "spin"),
            doc="the object also turns at t = 0 at this rate (rad/s) about the axis along it through its centre "
                "of mass: a node at rest position X starts at `initial_velocity + w x (X - c)`")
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
