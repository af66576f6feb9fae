"""The metals' microfacet reflection (render.microfacet): each term evaluated on its own by the
shader's own functions (a small kernel over arrays of cosines), and through the renderer: a
rougher metal has a lower, wider highlight."""
import math
from dataclasses import replace

import numpy as np
import taichi as ti

from fissure.render import microfacet
from fissure.render.camera import Camera, Light
from fissure.render.looks import Look
from fissure.render.primitives import sphere
from fissure.render.raster import vec3
from fissure.render.renderer import render_frame
from fissure.render.style import Style

F32Arr = ti.types.ndarray(dtype=ti.f32, ndim=1)
GOLD_F0 = (1.0, 0.66, 0.2)


@ti.kernel
def _distribution(cos_h: F32Arr, alpha: ti.f32, out: F32Arr):
    for i in cos_h:
        out[i] = microfacet.ggx_distribution(cos_h[i], alpha)


@ti.kernel
def _fresnel(cos_theta: F32Arr, f0: ti.f32, out: F32Arr):
    for i in cos_theta:
        out[i] = microfacet.fresnel_schlick(vec3(f0, f0, f0), cos_theta[i]).x


@ti.kernel
def _geometry(cos_v: F32Arr, cos_l: F32Arr, roughness: ti.f32, out: F32Arr):
    for i in cos_v:
        out[i] = microfacet.smith_geometry(cos_v[i], cos_l[i], roughness)


@ti.kernel
def _environment_weight(cos_v: F32Arr, f0: ti.f32, roughness: ti.f32, out: F32Arr):
    for i in cos_v:
        out[i] = microfacet.environment_weight(vec3(f0, f0, f0), roughness, cos_v[i]).x


def _f32(values) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=np.float32)


def test_ggx_distribution_of_normals_projects_to_unit_area():
    """The integral of D(h) cos(theta_h) over the hemisphere is 1 for every alpha (Walter et al.
    2007, eq. 4): the microfacets cover the macro surface exactly once."""
    theta = np.linspace(0.0, math.pi / 2, 200001)
    cos_h = _f32(np.cos(theta))
    for alpha in (0.05, 0.2, 0.5, 1.0):
        d = np.empty_like(cos_h)
        _distribution(cos_h, alpha, d)
        integrand = d.astype(float) * np.cos(theta) * np.sin(theta) * 2 * math.pi
        total = float(np.sum((integrand[1:] + integrand[:-1]) / 2 * np.diff(theta)))
        assert abs(total - 1.0) < 2e-3, (alpha, total)


def test_schlick_fresnel_is_f0_head_on_and_1_at_grazing():
    cos_theta = _f32([1.0, 0.5, 0.1, 0.0])
    for f0 in (0.04, 0.66, 1.0):
        out = np.empty_like(cos_theta)
        _fresnel(cos_theta, f0, out)
        assert abs(out[0] - f0) < 1e-6 and abs(out[-1] - 1.0) < 1e-6, (f0, out)
        assert np.all(np.diff(out) >= -1e-7), out  # rises towards grazing


def test_smith_geometry_is_1_head_on_and_falls_to_0_at_grazing():
    cos = _f32([1.0, 0.7, 0.3, 0.05, 0.0])
    for roughness in (0.1, 0.5, 1.0):
        out = np.empty_like(cos)
        _geometry(cos, _f32(np.ones_like(cos)), roughness, out)
        assert abs(out[0] - 1.0) < 1e-6 and out[-1] == 0.0, out
        assert np.all(np.diff(out) < 0), out
    rough, smooth = np.empty_like(cos), np.empty_like(cos)
    _geometry(cos, cos, 1.0, rough)
    _geometry(cos, cos, 0.1, smooth)
    assert np.all(rough[1:-1] < smooth[1:-1])  # rough microfacets shadow each other more


def test_a_metal_reflects_at_most_what_arrives_and_all_of_it_when_white_and_smooth():
    cos_v = _f32(np.linspace(0.02, 1.0, 50))
    for roughness in (0.0, 0.3, 0.7, 1.0):
        for f0 in (0.2, 1.0):
            out = np.empty_like(cos_v)
            _environment_weight(cos_v, f0, roughness, out)
            assert np.all((out > 0) & (out <= 1.01)), (roughness, f0, out.min(), out.max())
    out = np.empty_like(cos_v)
    _environment_weight(cos_v, 1.0, 0.0, out)
    assert abs(out[-1] - 1.0) < 0.01, out[-1]


DARK = Style(ground=False, background_top=(0.0, 0.0, 0.0), background_bottom=(0.0, 0.0, 0.0), supersample=1,
             shadow_map=256)
CLOSE = Camera(position=(0.0, 0.0, 1.6), target=(0.0, 0.0, 0.0))


def _highlight_of(roughness: float) -> np.ndarray:
    """Red channel of a gold ball lit by the key alone, no environment (it is black)."""
    look = Look("gold", {"roughness": roughness, "reflection": 0.0, "tint": 0.0})
    light = Light(direction=(0.3, 0.4, 1.0), intensity=0.3, ambient=0.0, fill=0.0)
    image = render_frame(sphere((0, 0, 0), 0.4, 48, 64), CLOSE, light, replace(DARK, looks=(look,)), (96, 72))
    return image[..., 0].astype(float)


def test_a_rougher_metal_has_a_lower_wider_highlight():
    smooth, rough = _highlight_of(0.2), _highlight_of(0.55)
    assert rough.max() < smooth.max(), (rough.max(), smooth.max())

    def spread(image):  # pixels within 30 % of the peak brightness above the diffuse floor
        floor = np.percentile(image[image > 0], 20)
        return int(np.count_nonzero(image - floor > 0.7 * (image.max() - floor)))

    assert spread(rough) > 2 * spread(smooth), (spread(rough), spread(smooth))



def test_an_earlier_runs_gold_look_record_still_reads_without_its_shininess():
    """render.json of a run made before metals had roughness: `fissure render DIR` still reads it
    (the Blinn-Phong exponent dropped, roughness at its default); a new look may not set it."""
    import pytest

    old = {"kind": "gold", "params": {"color": [1.0, 0.7, 0.3], "shininess": 40.0, "specular": 1.0}}
    (look,) = Style(looks=(old,)).looks
    assert look.get("roughness") == Look("gold").get("roughness") and look.get("color") == (1.0, 0.7, 0.3)
    assert "shininess" not in look.params
    with pytest.raises(ValueError, match="shininess"):
        Look("gold", {"shininess": 40.0})
