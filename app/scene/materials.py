"""[materials.NAME] and its look table: the material's physics is the simulation's Material (its
keys declared there and by its tet terms: sim.model.material, sim.terms.registry); the scene adds
its name and how it is drawn (render.looks)."""
from __future__ import annotations

from dataclasses import dataclass

from fissure.app.scene.values import LENGTH, RGB, UNIT, VEC3, Vec3
from fissure.render import looks
from fissure.sim.keys import Choice, Integer, Real, Vector, key
from fissure.sim.model.material import Material

LOOK_KINDS = looks.KINDS


@dataclass(frozen=True, kw_only=True)
class LookSpec:
    """[materials.NAME.look]: how the renderer draws the material (render.looks); None = the
    kind's default (render.looks.PARAMS). `fat_source` is filled in by the loader: the (object,
    impurity layer) whose value is the steak's fat."""

    kind: str = key("plain", Choice(LOOK_KINDS), ("type", "look", "style"),
            doc="the look: `wood` rings about an axis, grain streaks along it, darker heartwood near it; `steak` "
                "muscle red with streaks along the fibres, torn fibre bundles on its cracks, and pale, glossy fat "
                "where an impurity layer is 1; `gold` "
                "metal (a microfacet highlight and reflections of the sky and ground, Fresnel-tinted); `alloy` "
                "a redder gold with copper speckles; `porcelain` glossy white glaze, a matte body on the cracks; "
                "`bread` golden-brown crust, pale crumb with pores")
    color: Vec3 | None = key(None, RGB, ("colour", "base_color"),
            doc="the base colour: wood's early wood, steak's muscle, a metal's reflectance at normal incidence, "
                "porcelain's glaze, bread's crumb")
    ring_color: Vec3 | None = key(None, RGB, ("ring_colour", "latewood_color"),
            doc="`wood`: the latewood at the end of each ring")
    heart_color: Vec3 | None = key(None, RGB, ("heart_colour", "heartwood_color"),
            doc="`wood`: the early wood near the axis (heartwood)")
    fat_color: Vec3 | None = key(None, RGB, ("fat_colour",),
            doc="`steak`: the fat (paler than the lean)")
    speckle_color: Vec3 | None = key(None, RGB, ("speckle_colour", "copper_color"),
            doc="`alloy`: the copper speckles")
    interior_color: Vec3 | None = key(None, RGB, ("interior_colour", "body_color"),
            doc="`porcelain`: the unglazed body that crack faces show")
    crust_color: Vec3 | None = key(None, RGB, ("crust_colour",),
            doc="`bread`: the crust")
    axis: Vec3 | None = key(None, Vector(3, Real(), nonzero=True), ("direction", "fibre_axis", "fiber_axis"),
            doc="`wood`: the log's axis (rings about it, grain along it); `steak`: the fibre direction (its "
                "streaks, and the torn fibre bundles of its crack faces, run along it)",
            default_text="the `direction` of the first object made of the material whose `fibre` is `uniform`, "
                         "else `[1, 0, 0]`")
    origin: Vec3 | None = key(None, VEC3, ("center", "centre", "pith"),
            doc="`wood`: a point on the log's axis (absolute rest coordinates, m); put it outside the object for "
                "flat-sawn boards",
            default_text="the centre of the material's rest bounding box")
    ring_spacing: float | None = key(None, LENGTH, ("ring_width", "rings"),
            doc="`wood`: distance between rings (m)")
    ring_contrast: float | None = key(None, UNIT,
            doc="`wood`: how far the latewood goes towards `ring_color`")
    ring_noise: float | None = key(None, Real(ge=0, le=2), ("ring_wobble",),
            doc="`wood`: how much the rings wobble, in ring spacings")
    grain: float | None = key(None, UNIT, ("grain_contrast", "streaks"),
            doc="`wood`: contrast of the grain streaks along the axis")
    grain_scale: float | None = key(None, LENGTH, ("grain_size",),
            doc="`wood`: width of the grain streaks across the axis (m; 60 times longer along it)")
    heart_radius: float | None = key(None, LENGTH, ("heartwood_radius",),
            doc="`wood`: radius of the heartwood about the axis (m)")
    splinter_share: float | None = key(None, UNIT, ("splinter", "splinter_size"),
            doc="`wood`: a piece less than this share of the size of the material's largest piece in the frame "
                "(across its rest bounding box) is a splinter, drawn paler and lighter than the log (fading out "
                "by twice this share)")
    splinter_lighten: float | None = key(None, UNIT, ("splinter_lightness",),
            doc="`wood`: how much paler and lighter a splinter is (0: the log's colour)")
    streak: float | None = key(None, UNIT, ("streaks_contrast", "fibre_contrast"),
            doc="`steak`: contrast of the streaks along the fibres")
    streak_scale: float | None = key(None, LENGTH, ("streak_size", "fibre_size"),
            doc="`steak`: width of a streak across the fibres (m)")
    fat_layer: int | None = key(None, Integer(ge=-1), ("fat", "fat_impurity", "impurity"),
            doc="`steak`: which `[[objects.impurity]]` layer of the first object made of this material (its "
                "`material` or a region's) is the fat: the same image, channel, projection, axis and bounds as "
                "the layer that weakens the steak, so cracks run through the fat you see; `-1`: no fat",
            default_text="`0` (the first layer, if the object has one; else no fat)")
    fat_threshold: float | None = key(None, UNIT,
            doc="`steak`: the layer value where muscle turns to fat")
    fat_softness: float | None = key(None, Real(ge=0, le=0.5),
            doc="`steak`: half-width of the blend around `fat_threshold` (0: a hard edge)")
    fat_specular: float | None = key(None, Real(ge=0, le=4), ("fat_gloss",),
            doc="`steak`: strength of the key light's highlight on the fat (`specular` is the lean's): fat is "
                "glossier than the muscle")
    speckle: float | None = key(None, UNIT, ("speckles", "speckle_density"),
            doc="`alloy`: the share of cells of size `speckle_scale` that hold a speckle")
    speckle_scale: float | None = key(None, LENGTH, ("speckle_size",),
            doc="`alloy`: cell size of the speckles (m)")
    crust_depth: float | None = key(None, LENGTH, ("crust", "crust_thickness"),
            doc="`bread`: crust thickness (m): outer faces are crust, crack faces within this distance of the "
                "rest bounds (`bounds_min`, `bounds_max`) too")
    pores: float | None = key(None, UNIT, ("porosity", "pore_size"),
            doc="`bread`: size of the pores in the crumb, relative to their spacing")
    pore_scale: float | None = key(None, LENGTH, ("pore_spacing",),
            doc="`bread`: spacing of the pores (m)")
    bounds_min: Vec3 | None = key(None, VEC3, ("min",),
            doc="`bread`: the low corner of the box the crust depth is measured from (absolute rest coordinates, "
                "m; a box-shaped loaf: its surface); give both or neither",
            default_text="the material's rest bounding box")
    bounds_max: Vec3 | None = key(None, VEC3, ("max",),
            doc="`bread`: its high corner",
            default_text="the material's rest bounding box",
            range_text="> `bounds_min`")
    specular: float | None = key(None, Real(ge=0, le=4), ("spec",),
            doc="strength of the key light's highlight (for metals, times the Fresnel-tinted colour)")
    shininess: float | None = key(None, Real(gt=0, le=10000), ("gloss", "exponent"),
            doc="not `gold`, `alloy`: Blinn-Phong exponent: larger is a smaller, sharper highlight")
    roughness: float | None = key(None, UNIT, ("metal_roughness",),
            doc="`gold`, `alloy`: microfacet (GGX) roughness: 0 a mirror, 1 matte; rougher is a lower, wider "
                "highlight and a blurrier reflection of the sky")
    reflection: float | None = key(None, Real(ge=0, le=2), ("reflectivity", "env"),
            doc="strength of the reflected environment (the sky gradient of `[render]` above the horizon, the "
                "ground below; for metals also a bright region of sky about the key light, all blurred by "
                "`roughness`), times Fresnel")
    tint: float | None = key(None, UNIT, ("piece_tint", "fragment_tint"),
            doc="how much fragments differ in brightness (1: within +-15 %), so pieces stay apart; no hue shift")
    seed: int | None = key(None, Integer(ge=0, le=2**24 - 1), ("noise_seed",),
            doc="the noise's seed (integer hashes: the same pattern on every run, independent of `scene.seed`)")
    fat_source: tuple | None = None  # (object index, impurity layer index), set by the loader

    def params(self) -> dict:
        """The render.looks parameters given in the file (the rest take the kind's defaults)."""
        from fissure.render.looks import keys_of

        return {k: getattr(self, k) for k in keys_of(self.kind) if getattr(self, k) is not None}


@dataclass(frozen=True, kw_only=True)
class MaterialSpec(Material):
    """[materials.NAME]: the material's physics (its keys are sim.model.material.Material's and
    its tet terms', sim.terms.registry) and how it is drawn."""

    name: str
    color: Vec3 = key((0.75, 0.72, 0.68), RGB, ("colour",), doc="RGB albedo of the outer surface",
                      range_text="each in [0, 1]")
    interior_color: Vec3 = key((0.85, 0.45, 0.35), RGB, ("interior_colour", "crack_color"),
                               doc="RGB albedo of crack faces", range_text="each in [0, 1]")
    look: LookSpec | None = None  # the [materials.NAME.look] table
