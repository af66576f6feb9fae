"""Solid textures (render.looks says what each look is): per-sample colour fields of the rest
position and the reflectance that goes with them, as Taichi functions the shading pass calls.

One function per look kind (wood_surface, ...), each reading its own parameters by name from its
material's row (render.looks.LAYOUT) and returning the finished Surface; look_surface picks one
by the row's kind. A new kind is its PARAMS entries, its function and its line in look_surface.
The noise is render.noise. As in raster.py and shade.py, everything is ti.f32 and every float
literal is wrapped."""

import taichi as ti  # no `from __future__ import annotations`: kernels need real annotation objects

from fissure.render.looks import KIND_ID, LAYOUT
from fissure.render.microfacet import (SCHLICK_POWER, dominant_direction, environment_weight, ggx_highlight, horizon_blend,
                               key_glow)
from fissure.render.noise import cells, f32, fbm, hash3, mix, smooth, unit_of, value_noise
from fissure.render.raster import vec3

# What look_light needs of a sample. roughness = 0: a dielectric, lit with a Blinn-Phong highlight
# of colour `spec` and exponent `shininess`, mirroring the environment in colour `refl`.
# roughness > 0: a metal of Fresnel colour f0, lit with a GGX highlight (times `spec`) and the
# roughness-blurred environment (times `refl`), Fresnel applied there (render.microfacet).
Surface = ti.types.struct(albedo=vec3, spec=vec3, shininess=ti.f32, refl=vec3, roughness=ti.f32, f0=vec3)

PLAIN, WOOD, STEAK, GOLD, ALLOY, PORCELAIN, BREAD = (KIND_ID[k] for k in (
    "plain", "wood", "steak", "gold", "alloy", "porcelain", "bread"))
KIND_AT = LAYOUT["plain"]["kind"]  # the header: at the same offset in every kind's row
# Lengths the shader divides by never go below this (Look accepts 0); gold's crack grain reads it
# as its (absent) speckle scale.
MIN_SCALE = 1e-6
# A look's noise seed: its `seed` spread by a prime, plus its kind, so two looks of different
# kinds with the same seed do not draw the same noise.
SEED_STRIDE = 977

# Wood. The rings wobble slowly around and along the log: the wobble noise's features are
# WOOD_WOBBLE_SIZE ring spacings across and WOOD_WOBBLE_STRETCH times longer along the axis, and
# ring_noise = 1 moves a ring by up to WOOD_WOBBLE_RINGS spacings either way.
WOOD_WOBBLE_SIZE, WOOD_WOBBLE_STRETCH, WOOD_WOBBLE_OCTAVES, WOOD_WOBBLE_RINGS = 2.5, 30.0, 2, 2.0
# Each ring turns from earlywood to latewood at its own point of the ring (hashed per ring):
# between WOOD_LATE_START and WOOD_LATE_START + WOOD_LATE_SPREAD, fully latewood by WOOD_LATE_END.
WOOD_LATE_START, WOOD_LATE_SPREAD, WOOD_LATE_END = 0.45, 0.3, 0.97
# Heartwood fades out between these fractions of heart_radius; its latewood is darker too.
WOOD_HEART_INNER, WOOD_HEART_OUTER, WOOD_HEART_LATE_DARKEN = 0.75, 1.25, 0.3
# Grain: streaks far longer along the fibres (the axis) than across them.
WOOD_GRAIN_STRETCH, WOOD_GRAIN_OCTAVES = 60.0, 3
# Torn fibres on a crack face: a little lighter and rougher than a planed face.
WOOD_CRACK_LIGHTEN, WOOD_CRACK_SHINE = 1.06, 0.5
WOOD_RING_SEED, WOOD_GRAIN_SEED = 3, 11
# A splinter at splinter_lighten = 1: WOOD_SPLINTER_DESATURATE of the way to grey and
# WOOD_SPLINTER_BRIGHTEN times brighter; a piece WOOD_SPLINTER_FADE times splinter_share of the
# largest piece is the log's colour again.
WOOD_SPLINTER_DESATURATE, WOOD_SPLINTER_BRIGHTEN, WOOD_SPLINTER_FADE = 0.45, 1.6, 2.0

# Steak: coarse streaks STEAK_FIBRE_STRETCH times longer along the fibres than across, and a fine
# texture (STEAK_FINE_SIZE streak scales across, STEAK_FINE_STRETCH along) at STEAK_FINE_STREAK
# of the streak strength, which also mottles the fat.
STEAK_FIBRE_STRETCH, STEAK_COARSE_OCTAVES = 12.0, 3
STEAK_FINE_SIZE, STEAK_FINE_STRETCH, STEAK_FINE_STREAK = 0.3, 5.0, 0.5
STEAK_FAT_LOW, STEAK_FAT_SPAN = 0.94, 0.12  # the fat's brightness: 0.94 to 1.06
STEAK_FINE_SEED = 5
# A crack face tears between the fibre bundles: bundles STEAK_BUNDLE_SIZE streak scales across and
# STEAK_BUNDLE_STRETCH along the fibres, their brightness +- STEAK_BUNDLE_STREAK, and where a
# bundle's noise is below 1 - STEAK_SEAM_FROM a seam up to STEAK_SEAM_SHADE darker between them.
STEAK_BUNDLE_SIZE, STEAK_BUNDLE_STRETCH, STEAK_BUNDLE_STREAK = 0.45, 40.0, 0.3
STEAK_SEAM_FROM, STEAK_SEAM_SHADE = 0.6, 0.45
STEAK_BUNDLE_SEED = 13

# Gold and alloy. A metal's diffuse is a small share of its Fresnel colour: nearly all of its
# light is the highlight and the reflection.
METAL_DIFFUSE = 0.06
ALLOY_SPECK_IN, ALLOY_SPECK_OUT = 0.32, 0.42  # a speckle's solid radius and where its soft edge ends, in cells
# A crack face: grainy (grains METAL_CRACK_GRAIN of the speckle scale, plus METAL_CRACK_GRAIN_MIN
# metres; its colour scaled by METAL_CRACK_SHADE_LOW to LOW + SPAN) and duller than the polished
# outside: METAL_CRACK_ROUGHEN of the way from its roughness to 1, reflecting a little less.
METAL_CRACK_GRAIN, METAL_CRACK_GRAIN_MIN = 0.25, 0.0005
METAL_CRACK_SHADE_LOW, METAL_CRACK_SHADE_SPAN = 0.8, 0.2
METAL_CRACK_ROUGHEN, METAL_CRACK_REFLECTION = 0.5, 0.55
# roughness 0 means a dielectric to look_light: a metal is never smoother than this
METAL_MIN_ROUGHNESS = 0.02
METAL_CRACK_SEED = 9

# Porcelain: the glaze's Fresnel reflectance at normal incidence (a glass of index ~1.5); a crack
# shows the unglazed body: matte, faintly granular (grains PORCELAIN_BODY_GRAIN metres, +- 5 %).
PORCELAIN_GLAZE_F0 = 0.04
PORCELAIN_BODY_GRAIN, PORCELAIN_BODY_LOW, PORCELAIN_BODY_SPAN = 0.0015, 0.95, 0.1
PORCELAIN_BODY_SPECULAR, PORCELAIN_BODY_SHININESS = 0.03, 8.0

# Bread. On a crack the crust is full within BREAD_CRUST_FULL of crust_depth of the rest bounds
# and gone at crust_depth; it browns unevenly (patches BREAD_BROWN_SIZE metres) and blisters
# (BREAD_BLISTER_SIZE), and lightens towards the crumb (by BREAD_CRUST_LIGHTEN, towards
# BREAD_CRUST_INNER of the crumb's colour).
BREAD_CRUST_FULL = 0.55
BREAD_BROWN_SIZE, BREAD_BROWN_OCTAVES, BREAD_BROWN_LOW, BREAD_BROWN_SPAN = 0.03, 3, 0.8, 0.45
BREAD_BLISTER_SIZE, BREAD_BLISTER_LOW, BREAD_BLISTER_SPAN = 0.004, 0.9, 0.2
BREAD_CRUST_INNER, BREAD_CRUST_LIGHTEN = 0.9, 0.6
# Pores: one about each cell's feature point (cells of pore_scale; only the nearest point is
# read, so BREAD_PORE_DENSITY, the marked share, does not matter); radius (in cells) from
# BREAD_PORE_MIN at pores = 0 to BREAD_PORE_MIN + BREAD_PORE_SPAN at pores = 1, its edge soft
# from BREAD_PORE_EDGE of it. Inside a pore the crumb is in shadow: BREAD_PORE_SHADE darker.
BREAD_PORE_DENSITY, BREAD_PORE_MIN, BREAD_PORE_SPAN, BREAD_PORE_EDGE, BREAD_PORE_SHADE = 1.0, 0.25, 0.35, 0.7, 0.5
# The crumb's own texture, at half the pore scale: brightness 0.92 to 1.08.
BREAD_CRUMB_GRAIN, BREAD_CRUMB_LOW, BREAD_CRUMB_SPAN = 0.5, 0.92, 0.16
BREAD_BROWN_SEED, BREAD_PORE_SEED, BREAD_CRUMB_SEED, BREAD_BLISTER_SEED = 1, 2, 4, 6

# The environment seen in reflections: the sky, mostly desaturated (a blue sky tints gold green)
# and a little brighter than the background; the ground in the ambient light only (it is in the
# shadow of what reflects it, mostly), so a metal's faces read light above and dark below.
ENV_DESATURATE, ENV_SKY_GAIN, ENV_GROUND_GAIN = 0.7, 1.15, 0.25
# A wide, soft horizon: a flat face's reflections change across it with the view direction.
ENV_HORIZON_LOW, ENV_HORIZON_HIGH = -0.55, 0.3
# A metal's horizon is narrower (its roughness blurs it), so a bent face shows the horizon as a
# line that follows the bend; the key light's region of sky is brighter by up to KEY_GLOW_GAIN
# times the key's intensity (render.microfacet.key_glow gives its shape).
METAL_HORIZON_LOW, METAL_HORIZON_HIGH = -0.12, 0.12
KEY_GLOW_GAIN = 0.8
# The ground a metal mirrors is in the ambient light and this share of the key's (the ground in
# front of an object is mostly out of its shadow; all of the key's washes the metal out).
METAL_GROUND_SUNLIT = 0.5
# The sky a metal mirrors is dimmer than the background (a polished face facing it is then below
# white, leaving room above for the highlight); what a highlight has above white goes
# METAL_WHITE_SPILL of the way into white.
METAL_SKY_EXPOSURE, METAL_WHITE_SPILL = 0.8, 0.25
# The far ground is darker (METAL_HORIZON_DARK less at the horizon, full by METAL_HORIZON_FAR below
# it): a dark band under a bright sky, the line a polished bend shows.
METAL_HORIZON_DARK, METAL_HORIZON_FAR = 0.6, 0.5


@ti.func
def param(looks: ti.template(), m, kind: ti.template(), name: ti.template()):
    """Number `name` of material row m, whose look is a `kind`."""
    return looks[m, ti.static(LAYOUT[kind][name])]


@ti.func
def param3(looks: ti.template(), m, kind: ti.template(), name: ti.template()):
    """Colour or vector `name` of material row m, whose look is a `kind`."""
    at = ti.static(LAYOUT[kind][name])
    return vec3(looks[m, at], looks[m, at + 1], looks[m, at + 2])


@ti.func
def scale_param(looks: ti.template(), m, kind: ti.template(), name: ti.template()):
    """Length `name`, kept off 0: the shader divides by it."""
    return ti.max(param(looks, m, kind, name), f32(MIN_SCALE))


@ti.func
def look_seed(looks: ti.template(), m, kind: ti.template()):
    """The u32 seed of the look's noise (SEED_STRIDE)."""
    return ti.cast(param(looks, m, kind, "seed"), ti.u32) * ti.u32(SEED_STRIDE) + ti.u32(KIND_ID[kind])


@ti.func
def split_along(d, axis):
    """(the part of d across the unit axis, the distance along it)."""
    along = d.dot(axis)
    return d - along * axis, along


@ti.func
def dielectric(looks: ti.template(), m, kind: ti.template(), albedo, shininess):
    """A surface with the kind's white highlight and no reflection."""
    return Surface(albedo=albedo, spec=param(looks, m, kind, "specular") * vec3(1.0, 1.0, 1.0), shininess=shininess,
                   refl=vec3(0.0, 0.0, 0.0), roughness=f32(0.0), f0=vec3(0.0, 0.0, 0.0))


@ti.func
def plain_surface(looks: ti.template(), m, rest, crack, field_value, tint, cos_view, size):
    """Black, no highlight: never drawn (the shader lights plain faces without a look)."""
    return Surface(albedo=vec3(0.0, 0.0, 0.0), spec=vec3(0.0, 0.0, 0.0), shininess=f32(0.0),
                   refl=vec3(0.0, 0.0, 0.0), roughness=f32(0.0), f0=vec3(0.0, 0.0, 0.0))


@ti.func
def wood_surface(looks: ti.template(), m, rest, crack, field_value, tint, cos_view, size):
    """Growth rings about the axis, latewood in each, heartwood near the axis, grain along it."""
    seed = look_seed(looks, m, "wood")
    axis = param3(looks, m, "wood", "axis")
    radial, along = split_along(rest - param3(looks, m, "wood", "origin"), axis)
    r = radial.norm()
    spacing = scale_param(looks, m, "wood", "ring_spacing")
    wobble = fbm(radial / (f32(WOOD_WOBBLE_SIZE) * spacing) + axis * (along / (f32(WOOD_WOBBLE_STRETCH) * spacing)),
                 seed, WOOD_WOBBLE_OCTAVES)
    shift = param(looks, m, "wood", "ring_noise") * spacing * f32(WOOD_WOBBLE_RINGS) * (wobble - f32(0.5)) * f32(2.0)
    phase = (r + shift) / spacing
    ring = ti.floor(phase)
    t = phase - ring
    start = f32(WOOD_LATE_START) + f32(WOOD_LATE_SPREAD) * unit_of(
        hash3(ti.cast(ring, ti.i32), 0, 0, seed + ti.u32(WOOD_RING_SEED)))
    late = smooth(start, f32(WOOD_LATE_END), t)
    late = late * late
    heart_r = param(looks, m, "wood", "heart_radius")
    heart = f32(1.0) - smooth(f32(WOOD_HEART_INNER) * heart_r, f32(WOOD_HEART_OUTER) * heart_r, r)
    early = mix(param3(looks, m, "wood", "color"), param3(looks, m, "wood", "heart_color"), heart)
    latewood = param3(looks, m, "wood", "ring_color") * (f32(1.0) - f32(WOOD_HEART_LATE_DARKEN) * heart)
    albedo = mix(early, latewood, param(looks, m, "wood", "ring_contrast") * late)
    grain_scale = scale_param(looks, m, "wood", "grain_scale")
    g = fbm(radial / grain_scale + axis * (along / (f32(WOOD_GRAIN_STRETCH) * grain_scale)),
            seed + ti.u32(WOOD_GRAIN_SEED), WOOD_GRAIN_OCTAVES)
    albedo *= f32(1.0) + param(looks, m, "wood", "grain") * (f32(2.0) * g - f32(1.0))
    shininess = param(looks, m, "wood", "shininess")
    if crack:
        albedo *= f32(WOOD_CRACK_LIGHTEN)
        shininess *= f32(WOOD_CRACK_SHINE)
    # a splinter (a piece under splinter_share of the largest one; fading out by twice that) is
    # thin, freshly torn fibre: lighter and less saturated than the log it came off, so it reads
    # as a splinter. Relative, so that a matchstick's splinters are splinters too.
    share = scale_param(looks, m, "wood", "splinter_share")
    splinter = (f32(1.0) - smooth(share, f32(WOOD_SPLINTER_FADE) * share, size)) * param(
        looks, m, "wood", "splinter_lighten")
    grey = albedo.dot(vec3(0.2126, 0.7152, 0.0722))
    pale = ti.min(mix(albedo, vec3(grey, grey, grey), f32(WOOD_SPLINTER_DESATURATE)) * f32(WOOD_SPLINTER_BRIGHTEN),
                  vec3(1.0, 1.0, 1.0))
    return dielectric(looks, m, "wood", mix(albedo, pale, splinter) * tint, shininess)


@ti.func
def steak_surface(looks: ti.template(), m, rest, crack, field_value, tint, cos_view, size):
    """Muscle streaked along the fibres; fat where the supplied field is above fat_threshold, paler
    and glossier than the lean. A crack face is torn muscle: its fibre bundles show as fine
    streaks along the fibres with dark seams between them."""
    seed = look_seed(looks, m, "steak")
    axis = param3(looks, m, "steak", "axis")
    radial, along = split_along(rest, axis)  # no origin: the noise is about the rest-space origin
    scale = scale_param(looks, m, "steak", "streak_scale")
    coarse = fbm(radial / scale + axis * (along / (f32(STEAK_FIBRE_STRETCH) * scale)), seed, STEAK_COARSE_OCTAVES)
    fine = value_noise(radial / (f32(STEAK_FINE_SIZE) * scale) + axis * (along / (f32(STEAK_FINE_STRETCH) * scale)),
                       seed + ti.u32(STEAK_FINE_SEED))
    streak = param(looks, m, "steak", "streak")
    muscle = param3(looks, m, "steak", "color") * (f32(1.0) + streak * (f32(2.0) * coarse - f32(1.0))
                                                    + f32(STEAK_FINE_STREAK) * streak * (f32(2.0) * fine - f32(1.0)))
    if crack:
        bundle = value_noise(radial / (f32(STEAK_BUNDLE_SIZE) * scale)
                             + axis * (along / (f32(STEAK_BUNDLE_STRETCH) * scale)), seed + ti.u32(STEAK_BUNDLE_SEED))
        seam = smooth(f32(STEAK_SEAM_FROM), f32(1.0), f32(1.0) - bundle)
        muscle *= (f32(1.0) + f32(STEAK_BUNDLE_STREAK) * (f32(2.0) * bundle - f32(1.0))) * (
            f32(1.0) - f32(STEAK_SEAM_SHADE) * seam)
    threshold, softness = param(looks, m, "steak", "fat_threshold"), param(looks, m, "steak", "fat_softness")
    fat = smooth(threshold - softness, threshold + softness, field_value)
    fat *= param(looks, m, "steak", "has_field")
    fat_colour = param3(looks, m, "steak", "fat_color") * (f32(STEAK_FAT_LOW) + f32(STEAK_FAT_SPAN) * fine)
    surface = dielectric(looks, m, "steak", mix(muscle, fat_colour, fat) * tint, param(looks, m, "steak", "shininess"))
    surface.spec = mix(param(looks, m, "steak", "specular"), param(looks, m, "steak", "fat_specular"), fat) * vec3(
        1.0, 1.0, 1.0)
    return surface


@ti.func
def metal(looks: ti.template(), m, kind: ti.template(), f0, grain_scale, seed, rest, crack, tint, cos_view):
    """Gold and alloy from their Fresnel colour f0 (the tint goes into it): a GGX highlight and
    the environment, both Fresnel-tinted (look_light); a crack face is grainy, rougher and
    reflects less."""
    f = f0
    roughness = param(looks, m, kind, "roughness")
    reflection = param(looks, m, kind, "reflection")
    if crack:
        grain = value_noise(rest / (f32(METAL_CRACK_GRAIN) * grain_scale + f32(METAL_CRACK_GRAIN_MIN)),
                            seed + ti.u32(METAL_CRACK_SEED))
        f *= f32(METAL_CRACK_SHADE_LOW) + f32(METAL_CRACK_SHADE_SPAN) * grain
        roughness = mix(roughness, f32(1.0), f32(METAL_CRACK_ROUGHEN))
        reflection *= f32(METAL_CRACK_REFLECTION)
    f *= tint
    return Surface(albedo=f32(METAL_DIFFUSE) * f, spec=param(looks, m, kind, "specular") * vec3(1.0, 1.0, 1.0),
                   shininess=f32(0.0), refl=reflection * vec3(1.0, 1.0, 1.0),
                   roughness=ti.min(ti.max(roughness, f32(METAL_MIN_ROUGHNESS)), f32(1.0)), f0=f)


@ti.func
def gold_surface(looks: ti.template(), m, rest, crack, field_value, tint, cos_view, size):
    """Polished gold."""
    return metal(looks, m, "gold", param3(looks, m, "gold", "color"), f32(MIN_SCALE), look_seed(looks, m, "gold"),
                 rest, crack, tint, cos_view)


@ti.func
def alloy_surface(looks: ti.template(), m, rest, crack, field_value, tint, cos_view, size):
    """Gold with speckles of speckle_color about the points of a `speckle` share of the cells of
    speckle_scale."""
    seed = look_seed(looks, m, "alloy")
    scale = scale_param(looks, m, "alloy", "speckle_scale")
    c = cells(rest / scale, seed, param(looks, m, "alloy", "speckle"))
    speck = f32(1.0) - smooth(f32(ALLOY_SPECK_IN), f32(ALLOY_SPECK_OUT), c.y)
    f0 = mix(param3(looks, m, "alloy", "color"), param3(looks, m, "alloy", "speckle_color"), speck)
    return metal(looks, m, "alloy", f0, scale, seed, rest, crack, tint, cos_view)


@ti.func
def porcelain_surface(looks: ti.template(), m, rest, crack, field_value, tint, cos_view, size):
    """Glaze (white highlight, clear-coat reflection); a crack face shows the matte body."""
    surface = dielectric(looks, m, "porcelain", param3(looks, m, "porcelain", "color"),
                         param(looks, m, "porcelain", "shininess"))
    if crack:
        grain = value_noise(rest / f32(PORCELAIN_BODY_GRAIN), look_seed(looks, m, "porcelain"))
        surface.albedo = param3(looks, m, "porcelain", "interior_color") * (
            f32(PORCELAIN_BODY_LOW) + f32(PORCELAIN_BODY_SPAN) * grain)
        surface.spec = f32(PORCELAIN_BODY_SPECULAR) * vec3(1.0, 1.0, 1.0)
        surface.shininess = f32(PORCELAIN_BODY_SHININESS)
    else:
        fresnel = f32(PORCELAIN_GLAZE_F0) + f32(1.0 - PORCELAIN_GLAZE_F0) * ti.pow(
            f32(1.0) - ti.min(ti.max(cos_view, f32(0.0)), f32(1.0)), f32(SCHLICK_POWER))
        surface.refl = param(looks, m, "porcelain", "reflection") * fresnel * vec3(1.0, 1.0, 1.0)
    surface.albedo *= tint
    return surface


@ti.func
def bread_crust(looks: ti.template(), m, rest, seed, depth):
    """The crust's colour at `depth` inside the rest bounds: browned, blistered, paler inside."""
    brown = fbm(rest / f32(BREAD_BROWN_SIZE), seed + ti.u32(BREAD_BROWN_SEED), BREAD_BROWN_OCTAVES)
    blister = value_noise(rest / f32(BREAD_BLISTER_SIZE), seed + ti.u32(BREAD_BLISTER_SEED))
    colour = param3(looks, m, "bread", "crust_color") * (f32(BREAD_BROWN_LOW) + f32(BREAD_BROWN_SPAN) * brown) * (
        f32(BREAD_BLISTER_LOW) + f32(BREAD_BLISTER_SPAN) * blister)
    inner = param3(looks, m, "bread", "color") * f32(BREAD_CRUST_INNER)
    toward = smooth(f32(0.0), param(looks, m, "bread", "crust_depth"), depth)
    return mix(colour, inner, f32(BREAD_CRUST_LIGHTEN) * toward)


@ti.func
def bread_crumb(looks: ti.template(), m, rest, seed):
    """The crumb's colour: pale, with pores (cells of pore_scale) in shadow."""
    scale = scale_param(looks, m, "bread", "pore_scale")
    c = cells(rest / scale, seed + ti.u32(BREAD_PORE_SEED), f32(BREAD_PORE_DENSITY))
    size = f32(BREAD_PORE_MIN) + f32(BREAD_PORE_SPAN) * param(looks, m, "bread", "pores")
    hole = f32(1.0) - smooth(size * f32(BREAD_PORE_EDGE), size, c.x)
    crumb = param3(looks, m, "bread", "color") * (f32(BREAD_CRUMB_LOW) + f32(BREAD_CRUMB_SPAN) * value_noise(
        rest / (f32(BREAD_CRUMB_GRAIN) * scale), seed + ti.u32(BREAD_CRUMB_SEED)))
    return crumb * (f32(1.0) - f32(BREAD_PORE_SHADE) * hole)


@ti.func
def bread_surface(looks: ti.template(), m, rest, crack, field_value, tint, cos_view, size):
    """Crust on the outer faces and near the rest bounds, crumb inside."""
    seed = look_seed(looks, m, "bread")
    lo, hi = param3(looks, m, "bread", "bounds_min"), param3(looks, m, "bread", "bounds_max")
    inside = ti.min(rest - lo, hi - rest)
    depth = ti.max(ti.min(inside.x, ti.min(inside.y, inside.z)), f32(0.0))
    crust_depth = param(looks, m, "bread", "crust_depth")
    crust = f32(1.0)
    if crack:
        crust = f32(1.0) - smooth(f32(BREAD_CRUST_FULL) * crust_depth, crust_depth, depth)
    albedo = mix(bread_crumb(looks, m, rest, seed), bread_crust(looks, m, rest, seed, depth), crust)
    return dielectric(looks, m, "bread", albedo * tint, param(looks, m, "bread", "shininess"))


@ti.func
def look_surface(looks: ti.template(), m, rest, crack, field_value, tint, cos_view, size):
    """The look of material row m at rest point `rest` (crack: 1 on a crack face; field_value:
    the supplied field there, 0 without one; tint: the fragment's tint; cos_view: normal . -view;
    size: the fragment's rest size over its material's largest piece's, render.renderer.relative_sizes)."""
    kind = ti.cast(looks[m, KIND_AT], ti.i32)
    surface = plain_surface(looks, m, rest, crack, field_value, tint, cos_view, size)
    if kind == WOOD:
        surface = wood_surface(looks, m, rest, crack, field_value, tint, cos_view, size)
    elif kind == STEAK:
        surface = steak_surface(looks, m, rest, crack, field_value, tint, cos_view, size)
    elif kind == GOLD:
        surface = gold_surface(looks, m, rest, crack, field_value, tint, cos_view, size)
    elif kind == ALLOY:
        surface = alloy_surface(looks, m, rest, crack, field_value, tint, cos_view, size)
    elif kind == PORCELAIN:
        surface = porcelain_surface(looks, m, rest, crack, field_value, tint, cos_view, size)
    elif kind == BREAD:
        surface = bread_surface(looks, m, rest, crack, field_value, tint, cos_view, size)
    return surface


@ti.func
def sky_radiance(scene, up):
    """The sky in reflections at height `up` (0 at the horizon, 1 straight up): background_bottom
    to background_top, mostly desaturated and a little brighter (ENV_*)."""
    sky = scene.sky_bottom + (scene.sky_top - scene.sky_bottom) * ti.sqrt(up)
    grey = sky.dot(vec3(0.2126, 0.7152, 0.0722))
    return mix(sky, vec3(grey, grey, grey), f32(ENV_DESATURATE)) * f32(ENV_SKY_GAIN)


@ti.func
def ground_radiance(scene, lights, sunlit):
    """The ground in reflections: in the ambient light plus `sunlit` times the key's (ENV_GROUND_GAIN
    of the background without a ground)."""
    ground = scene.sky_bottom * f32(ENV_GROUND_GAIN)
    if scene.ground:
        ground = scene.ground_albedo * (lights.ambient + sunlit * lights.key * ti.max(lights.key_dir.y, f32(0.0)))
    return ground


@ti.func
def environment(scene, lights, r):
    """Radiance from direction r: the sky gradient above the horizon (background_bottom at the
    horizon, background_top straight up), the lit ground below it, blended across the horizon."""
    sky = sky_radiance(scene, ti.min(ti.max(r.y, f32(0.0)), f32(1.0)))
    return mix(ground_radiance(scene, lights, f32(0.0)), sky, smooth(f32(ENV_HORIZON_LOW), f32(ENV_HORIZON_HIGH), r.y))


@ti.func
def metal_environment(scene, lights, normal, r, roughness):
    """What a metal of this roughness reflects about the mirror direction r: the sky of
    `environment` with a bright region about the key light; the ground in the key's light too (a
    metal's faces mostly see the ground in front of it, out of its shadow), darker towards the
    horizon; a narrower horizon (METAL_HORIZON_*); all blurred with roughness (render.microfacet)."""
    d = dominant_direction(normal, r, roughness)
    sky = sky_radiance(scene, ti.min(ti.max(d.y, f32(0.0)), f32(1.0))) * f32(METAL_SKY_EXPOSURE)
    sky += f32(KEY_GLOW_GAIN) * lights.key * key_glow(d, lights.key_dir, roughness) * vec3(1.0, 1.0, 1.0)
    above = horizon_blend(d.y, f32(METAL_HORIZON_LOW), f32(METAL_HORIZON_HIGH), roughness)
    near = f32(1.0) - horizon_blend(-d.y, f32(0.0), f32(METAL_HORIZON_FAR), roughness)
    ground = ground_radiance(scene, lights, f32(METAL_GROUND_SUNLIT)) * (f32(1.0) - f32(METAL_HORIZON_DARK) * near)
    return mix(ground, sky, above)


@ti.func
def look_light(lights, scene, surface, normal, view_dir, lit):
    """Lambert key (shadowed) + fill + ambient on the albedo; a dielectric adds a Blinn-Phong
    highlight in its specular colour and the environment in its reflection colour, a metal a GGX
    highlight and the blurred environment, Fresnel-weighted (render.microfacet)."""
    n_key = ti.max(normal.dot(lights.key_dir), f32(0.0))
    n_fill = ti.max(normal.dot(lights.fill_dir), f32(0.0))
    colour = surface.albedo * (lights.ambient + lights.key * lit * n_key + lights.fill * n_fill)
    r = view_dir - f32(2.0) * view_dir.dot(normal) * normal
    if surface.roughness > f32(0.0):
        colour += surface.spec * lights.key * lit * ggx_highlight(surface.f0, surface.roughness, normal, view_dir,
                                                                  lights.key_dir)
        colour += surface.refl * environment_weight(surface.f0, surface.roughness, -view_dir.dot(normal)) * (
            metal_environment(scene, lights, normal, r, surface.roughness))
        # the highlight of a point light outshines the display: scale it down whole rather than clip
        # each channel (a clipped gold highlight turns lemon yellow), then let part of the excess
        # spill into white, as film does: the hue stays gold, the hottest part pales
        peak = ti.max(ti.max(colour.x, ti.max(colour.y, colour.z)), f32(1.0))
        colour = mix(colour / peak, vec3(1.0, 1.0, 1.0), f32(METAL_WHITE_SPILL) * (f32(1.0) - f32(1.0) / peak))
    else:
        if n_key > f32(0.0):
            d = lights.key_dir - view_dir
            half = d / ti.sqrt(ti.max(d.dot(d), f32(1e-30)))
            colour += surface.spec * lights.key * lit * ti.pow(ti.max(normal.dot(half), f32(0.0)), surface.shininess)
        colour += surface.refl * environment(scene, lights, r)
    return colour
