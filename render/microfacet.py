"""Microfacet reflection of metals (render.texture's gold and alloy): the GGX highlight of the key
light and the reflection of an analytic sky, both blurred by the surface's roughness. Small
Taichi functions of cosines and colours, so tests can evaluate each one on its own.

`roughness` is the perceptual roughness a look gives (0: a mirror, 1: matte); the distribution's
alpha is its square. As in raster.py and shade.py, everything is ti.f32 and every float literal is
wrapped."""

import math

import taichi as ti  # no `from __future__ import annotations`: kernels need real annotation objects

from fissure.render.noise import f32, mix, smooth
from fissure.render.raster import vec3

# Below this alpha the distribution's peak (1 / (pi alpha^2)) outgrows f32 highlights and the
# lattice of samples misses it: a mirror is drawn as a very smooth metal.
MIN_ALPHA = 0.02
SCHLICK_POWER = 5.0
# The shader's diffuse term is albedo times irradiance (the Lambert BRDF's 1/pi folded into the
# light's units), so a BRDF times pi is what multiplies the irradiance here.
BRDF_TO_SHADER = math.pi

# The sky a metal reflects (render.texture.metal_environment) has a bright region about the key
# light, KEY_GLOW_WIDTH across (in 1 - cos) for a mirror. Roughness widens it and the horizon (by
# KEY_GLOW_BLUR and HORIZON_BLUR times alpha), lowering the glow's peak so that its total stays
# the same: an approximate prefiltering of the sky by the lobe.
KEY_GLOW_WIDTH, KEY_GLOW_BLUR = 0.12, 0.6
HORIZON_BLUR = 0.5


@ti.func
def alpha_of(roughness):
    """GGX alpha from perceptual roughness."""
    return ti.max(roughness * roughness, f32(MIN_ALPHA))  # Burley 2012, alpha = roughness^2


@ti.func
def ggx_distribution(n_dot_h, alpha):
    """D(h): the density of microfacet normals at cos(theta_h) = n_dot_h; D cos(theta_h)
    integrates to 1 over the hemisphere."""
    a2 = alpha * alpha
    c = ti.max(n_dot_h, f32(0.0))
    d = c * c * (a2 - f32(1.0)) + f32(1.0)
    return a2 / (f32(math.pi) * d * d)  # Walter et al. 2007, GGX distribution (Trowbridge & Reitz 1975)


@ti.func
def schlick_ggx(n_dot_x, k):
    c = ti.max(n_dot_x, f32(0.0))
    return c / (c * (f32(1.0) - k) + k)  # Schlick 1994, rational approximation of Smith's G1


@ti.func
def smith_geometry(n_dot_v, n_dot_l, roughness):
    """G(l, v): the share of microfacets both lit and seen (Smith, separable)."""
    k = (roughness + f32(1.0)) * (roughness + f32(1.0)) / f32(8.0)  # Karis 2013, k for analytic lights
    return schlick_ggx(n_dot_v, k) * schlick_ggx(n_dot_l, k)


@ti.func
def fresnel_schlick(f0, cos_theta):
    """Reflectance at cos_theta between the light and the microfacet normal: f0 at normal
    incidence, 1 at grazing."""
    k = ti.pow(f32(1.0) - ti.min(ti.max(cos_theta, f32(0.0)), f32(1.0)), f32(SCHLICK_POWER))
    return f0 + (vec3(1.0, 1.0, 1.0) - f0) * k  # Schlick 1994, Fresnel approximation


@ti.func
def ggx_highlight(f0, roughness, normal, view_dir, light_dir):
    """BRDF times cos(theta_l) times pi (BRDF_TO_SHADER): what multiplies the key's irradiance
    (view_dir points from the eye to the surface)."""
    to_eye = -view_dir
    n_dot_l = normal.dot(light_dir)
    n_dot_v = normal.dot(to_eye)
    out = vec3(0.0, 0.0, 0.0)
    if n_dot_l > f32(0.0) and n_dot_v > f32(0.0):
        d = light_dir + to_eye
        half = d / ti.sqrt(ti.max(d.dot(d), f32(1e-30)))
        alpha = alpha_of(roughness)
        specular = (ggx_distribution(normal.dot(half), alpha) * smith_geometry(n_dot_v, n_dot_l, roughness)
                    / (f32(4.0) * n_dot_v))  # Cook & Torrance 1982, D G F / (4 n.l n.v), times n.l
        out = f32(BRDF_TO_SHADER) * specular * fresnel_schlick(f0, half.dot(to_eye))
    return out


@ti.func
def environment_weight(f0, roughness, n_dot_v):
    """The share of the environment a rough metal reflects towards the eye (the GGX BRDF
    integrated against a uniform environment), per channel."""
    # Karis 2014, "Physically Based Shading on Mobile": EnvBRDFApprox (a fit of the split-sum table)
    r0 = roughness * f32(-1.0) + f32(1.0)
    r1 = roughness * f32(-0.0275) + f32(0.0425)
    r2 = roughness * f32(-0.572) + f32(1.04)
    r3 = roughness * f32(0.022) + f32(-0.04)
    a004 = ti.min(r0 * r0, ti.pow(f32(2.0), f32(-9.28) * ti.max(n_dot_v, f32(0.0)))) * r0 + r1
    scale = f32(-1.04) * a004 + r2
    bias = f32(1.04) * a004 + r3
    return f0 * scale + vec3(bias, bias, bias)


@ti.func
def dominant_direction(normal, reflected, roughness):
    """Where the reflection lobe of a rough surface points: from the mirror direction towards the
    normal as roughness grows."""
    alpha = roughness * roughness
    t = (f32(1.0) - alpha) * (ti.sqrt(f32(1.0) - alpha) + alpha)  # Lagarde & de Rousiers 2014, Frostbite
    d = mix(normal, reflected, t)
    return d / ti.sqrt(ti.max(d.dot(d), f32(1e-30)))


@ti.func
def key_glow(direction, key_dir, roughness):
    """The bright region of sky about the key light, blurred by roughness: an exponential lobe in
    1 - cos, its peak lowered as it widens so that its integral over the sphere stays the same."""
    width = f32(KEY_GLOW_WIDTH) + f32(KEY_GLOW_BLUR) * roughness * roughness
    away = f32(1.0) - direction.dot(key_dir)
    return f32(KEY_GLOW_WIDTH) / width * ti.exp(-away / width)


@ti.func
def horizon_blend(y, low, high, roughness):
    """0 below the horizon band, 1 above it; the band widens with roughness."""
    widen = f32(HORIZON_BLUR) * roughness * roughness
    return smooth(low - widen, high + widen, y)
