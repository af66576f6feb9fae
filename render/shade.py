"""The shading pass: each key-buffer sample reads the triangle that won it, recovers the hit point
exactly (ray-triangle intersection) and lights it: key light with a bilinear 2x2 PCF shadow lookup,
unshadowed fill, ambient, Blinn-Phong highlight. Samples without a triangle show the analytic
ground plane (shadowed too) or the background gradient. Each thread owns one output pixel and
box-filters its supersamples in linear space before encoding sRGB, so no linear image is stored.

As in raster.py: ti.f32 everywhere, every float literal wrapped, so the image does not depend on
Taichi's default_fp."""

import math

import numpy as np
import taichi as ti

from fissure.render.raster import EMPTY_KEY, ViewArg, key_depth, key_triangle, to_screen, to_view, vec3
from fissure.render.texture import look_light, look_surface

LightsArg = ti.types.struct(
    key_dir=vec3, key=ti.f32, fill_dir=vec3, fill=ti.f32, ambient=ti.f32, specular=ti.f32, shininess=ti.f32)
ShadowArg = ti.types.struct(view=ViewArg, bias=ti.f32, offset=ti.f32, enabled=ti.i32)
SceneArg = ti.types.struct(
    ground=ti.i32, ground_height=ti.f32, ground_albedo=vec3, centre=vec3, fade_start=ti.f32, fade_end=ti.f32,
    sky_top=vec3, sky_bottom=vec3)

CREASE_COS = math.cos(math.radians(20.0))  # vertex normal further than this from the face: a crease
DEGENERATE = 1e-12
F32Arr2 = ti.types.ndarray(dtype=ti.f32, ndim=2)


@ti.func
def f32(x):
    return ti.cast(x, ti.f32)


@ti.func
def unit(v):
    """v / |v| in v's own precision (Vector.normalized() comes back in the default float type)."""
    return v / ti.sqrt(ti.max(v.dot(v), f32(1e-30)))


@ti.func
def camera_ray(cam, x, y):
    """Direction through pixel sample (x, y), scaled so its component along the view axis is 1:
    the ray parameter is then the view depth, the same quantity the key buffer holds."""
    return cam.forward + ((x - cam.cx) / cam.scale) * cam.right - ((y - cam.cy) / cam.scale) * cam.up


@ti.func
def texel_sees(shadow_keys: ti.template(), x, y, depth):
    visible = f32(1.0)
    if 0 <= x < shadow_keys.shape[1] and 0 <= y < shadow_keys.shape[0]:
        key = shadow_keys[y, x]
        if key != ti.i64(EMPTY_KEY) and key_depth(key) < depth:
            visible = f32(0.0)
    return visible


@ti.func
def lit_fraction(shadow, shadow_keys: ti.template(), p, normal):
    """How much of the key light reaches p: the 2x2 shadow-map texels around it, each 1 if it sees
    p (or lies off the map), bilinearly weighted (PCF). The lookup point is pushed about a texel
    along the normal and the depth gets a bias, against acne."""
    lit = f32(1.0)
    if shadow.enabled:
        q = p + shadow.offset * normal
        s = to_screen(shadow.view, q)
        depth = to_view(shadow.view, q).z - shadow.bias
        gx, gy = s.x - f32(0.5), s.y - f32(0.5)  # texel centres at integer + 0.5
        x0, y0 = ti.cast(ti.floor(gx), ti.i32), ti.cast(ti.floor(gy), ti.i32)
        fx, fy = gx - ti.floor(gx), gy - ti.floor(gy)
        top = ((f32(1.0) - fx) * texel_sees(shadow_keys, x0, y0, depth)
               + fx * texel_sees(shadow_keys, x0 + 1, y0, depth))
        bottom = ((f32(1.0) - fx) * texel_sees(shadow_keys, x0, y0 + 1, depth)
                  + fx * texel_sees(shadow_keys, x0 + 1, y0 + 1, depth))
        lit = (f32(1.0) - fy) * top + fy * bottom
    return lit


@ti.func
def direct_light(lights, normal, view_dir, lit, albedo, specular):
    """Lambert key (shadowed) + Lambert fill + ambient, plus a Blinn-Phong highlight from the key."""
    n_key = ti.max(normal.dot(lights.key_dir), f32(0.0))
    n_fill = ti.max(normal.dot(lights.fill_dir), f32(0.0))
    colour = albedo * (lights.ambient + lights.key * lit * n_key + lights.fill * n_fill)
    if n_key > f32(0.0) and specular > f32(0.0):
        half = unit(lights.key_dir - view_dir)
        colour += specular * lights.key * lit * ti.pow(ti.max(normal.dot(half), f32(0.0)), lights.shininess)
    return colour


@ti.func
def sky(scene, y_frac):
    return scene.sky_top + (scene.sky_bottom - scene.sky_top) * y_frac


@ti.func
def corner_normal(normals: ti.template(), v, face_normal, side):
    """The smooth vertex normal (times side = -1 seen from behind) unless the surface folds sharply
    there (a box edge): then the face normal."""
    n = side * vec3(normals[v, 0], normals[v, 1], normals[v, 2])
    if n.dot(face_normal) < f32(CREASE_COS):
        n = face_normal
    return n


@ti.func
def rest_at(rest: ti.template(), ia, ib, ic, wb, wc):
    """The rest position at barycentrics (1 - wb - wc, wb, wc) of the hit point: barycentrics of the
    3D hit point, so perspective-correct."""
    wa = f32(1.0) - wb - wc
    return (wa * vec3(rest[ia, 0], rest[ia, 1], rest[ia, 2]) + wb * vec3(rest[ib, 0], rest[ib, 1], rest[ib, 2])
            + wc * vec3(rest[ic, 0], rest[ic, 1], rest[ic, 2]))


@ti.func
def hit_weights(t, origin, ray, points: ti.template(), faces: ti.template()):
    """(wb, wc, hit) of where the ray meets triangle t (Moller-Trumbore, clamped into the
    triangle); hit = 0 for a triangle seen edge-on (wb = wc = 1/3 then)."""
    ia, ib, ic = faces[t, 0], faces[t, 1], faces[t, 2]
    a = vec3(points[ia, 0], points[ia, 1], points[ia, 2])
    e1 = vec3(points[ib, 0], points[ib, 1], points[ib, 2]) - a
    e2 = vec3(points[ic, 0], points[ic, 1], points[ic, 2]) - a
    pvec = ray.cross(e2)
    det = e1.dot(pvec)
    wb, wc, hit = f32(1.0) / f32(3.0), f32(1.0) / f32(3.0), f32(0.0)
    if ti.abs(det) > f32(DEGENERATE):
        inv = f32(1.0) / det
        tvec = origin - a
        wb = ti.min(ti.max(tvec.dot(pvec) * inv, f32(0.0)), f32(1.0))
        qvec = tvec.cross(e1)
        wc = ti.min(ti.max(ray.dot(qvec) * inv, f32(0.0)), f32(1.0) - wb)
        hit = f32(1.0)
    return vec3(wb, wc, hit)


@ti.func
def surface_colour(t, origin, ray, points: ti.template(), normals: ti.template(), faces: ti.template(),
                   albedo: ti.template(), flat: ti.template(), lights, shadow, shadow_keys: ti.template(),
                   depth, rest: ti.template(), face_look: ti.template(), face_size: ti.template(), looks: ti.template(),
                   scene, field_value, use_looks: ti.template()):
    ia, ib, ic = faces[t, 0], faces[t, 1], faces[t, 2]
    a = vec3(points[ia, 0], points[ia, 1], points[ia, 2])
    b = vec3(points[ib, 0], points[ib, 1], points[ib, 2])
    c = vec3(points[ic, 0], points[ic, 1], points[ic, 2])
    e1, e2 = b - a, c - a
    face_normal = unit(e1.cross(e2))
    # the exact hit point and barycentrics of the winning triangle
    w = hit_weights(t, origin, ray, points, faces)
    wb, wc = w[0], w[1]
    hit = origin + depth * ray
    if w[2] > f32(0.0):
        hit = a + wb * e1 + wc * e2
    view_dir = unit(ray)
    side = f32(1.0)
    if face_normal.dot(view_dir) > f32(0.0):
        side = f32(-1.0)  # seen from behind (open fragment): light the side we see
        face_normal = -face_normal
    normal = face_normal
    if flat[t] == 0:
        wa = f32(1.0) - wb - wc
        normal = unit(wa * corner_normal(normals, ia, face_normal, side)
                      + wb * corner_normal(normals, ib, face_normal, side)
                      + wc * corner_normal(normals, ic, face_normal, side))
    lit = lit_fraction(shadow, shadow_keys, hit, face_normal)
    colour = vec3(albedo[t, 0], albedo[t, 1], albedo[t, 2])
    if ti.static(not use_looks):  # plain only: the face's own colour (the kernel instance of plain scenes)
        colour = direct_light(lights, normal, view_dir, lit, colour, lights.specular)
    elif face_look[t] < 0:
        colour = direct_light(lights, normal, view_dir, lit, colour, lights.specular)
    else:  # a solid texture of the rest position, interpolated at the exact hit point
        look = face_look[t]
        p_rest = rest_at(rest, ia, ib, ic, wb, wc)
        surface = look_surface(looks, look, p_rest, flat[t], field_value, colour, -normal.dot(view_dir), face_size[t])
        colour = look_light(lights, scene, surface, normal, view_dir, lit)
    return colour


@ti.func
def ground_colour(scene, lights, shadow, shadow_keys: ti.template(), hit, sky_colour):
    """Diffuse plane, shadowed, fading into the background far from the scene (no hard horizon)."""
    up = vec3(0.0, 1.0, 0.0)
    lit = lit_fraction(shadow, shadow_keys, hit, up)
    colour = direct_light(lights, up, up, lit, scene.ground_albedo, f32(0.0))
    dx, dz = hit.x - scene.centre.x, hit.z - scene.centre.z
    dist = ti.sqrt(dx * dx + dz * dz)
    fade = ti.min(ti.max((dist - scene.fade_start) / (scene.fade_end - scene.fade_start), f32(0.0)), f32(1.0))
    fade = fade * fade * (f32(3.0) - f32(2.0) * fade)
    return colour + (sky_colour - colour) * fade


@ti.func
def sample_colour(keys: ti.template(), shadow_keys: ti.template(), points: ti.template(), normals: ti.template(),
                  faces: ti.template(), albedo: ti.template(), flat: ti.template(), rest: ti.template(), face_look: ti.template(),
                  face_size: ti.template(), looks: ti.template(), fields: ti.template(), has_fields, cam, lights,
                  shadow, scene, y, x, use_looks: ti.template()):
    """Linear colour of key-buffer sample (y, x): the triangle that won it, the ground if that is
    nearer, else the background."""
    ray = camera_ray(cam, f32(x) + f32(0.5), f32(y) + f32(0.5))
    colour = sky(scene, (f32(y) + f32(0.5)) / f32(keys.shape[0]))
    key = keys[y, x]
    depth = f32(3.0e38)
    if key != ti.i64(EMPTY_KEY):
        depth = key_depth(key)
    on_ground = False
    if scene.ground and ray.y < f32(0.0) and cam.origin.y > scene.ground_height:
        t_ground = (scene.ground_height - cam.origin.y) / ray.y
        if t_ground < depth:
            on_ground = True
            colour = ground_colour(scene, lights, shadow, shadow_keys, cam.origin + t_ground * ray, colour)
    if key != ti.i64(EMPTY_KEY) and not on_ground:
        field_value = f32(0.0)
        if ti.static(use_looks):
            if has_fields:
                field_value = fields[y, x]
        colour = surface_colour(key_triangle(key), cam.origin, ray, points, normals, faces, albedo, flat,
                                lights, shadow, shadow_keys, depth, rest, face_look, face_size, looks, scene, field_value,
                                use_looks)
    return colour


@ti.kernel
def rest_samples(keys: ti.types.ndarray(dtype=ti.i64, ndim=2), points: F32Arr2, faces: ti.types.ndarray(dtype=ti.i32, ndim=2),
                 rest: F32Arr2, face_field: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 out_rest: ti.types.ndarray(dtype=ti.f32, ndim=3), out_slot: ti.types.ndarray(dtype=ti.i32, ndim=2),
                 cam: ViewArg):
    """Per key-buffer sample: the rest position under it and the field slot of its triangle (-1:
    none needed), for the host to evaluate supplied fields there."""
    for y, x in out_slot:
        out_slot[y, x] = -1
        key = keys[y, x]
        if key != ti.i64(EMPTY_KEY):
            t = key_triangle(key)
            if face_field[t] >= 0:
                ray = camera_ray(cam, f32(x) + f32(0.5), f32(y) + f32(0.5))
                w = hit_weights(t, cam.origin, ray, points, faces)
                p = rest_at(rest, faces[t, 0], faces[t, 1], faces[t, 2], w.x, w.y)
                for c in ti.static(range(3)):
                    out_rest[y, x, c] = p[c]
                out_slot[y, x] = face_field[t]


SRGB_BINS = 4096  # the sRGB curve climbs at most 255 * 12.92 codes per unit: under one code per bin


def srgb_tables() -> tuple[np.ndarray, np.ndarray]:
    """(thresholds f32[257], start i32[SRGB_BINS]). thresholds[v] is the linear value from which
    the 8-bit sRGB code is at least v (thresholds[0] = -1, thresholds[256] = 2); start[b] is the
    code at the low end of bin b of [0, 1]. The code of c in bin b is start[b] or start[b] + 1:
    exact rounding of the sRGB curve with two table reads instead of a pow per channel."""
    code = (np.arange(257) - 0.5) / 255.0
    thresholds = np.where(code <= 0.04045, code / 12.92, ((code + 0.055) / 1.055) ** 2.4).astype(np.float32)
    thresholds[0], thresholds[256] = -1.0, 2.0
    bin_low = (np.arange(SRGB_BINS) / SRGB_BINS).astype(np.float32)
    start = (np.searchsorted(thresholds, bin_low, side="right") - 1).astype(np.int32)
    return thresholds, start


SRGB_THRESHOLDS, SRGB_START = srgb_tables()


@ti.func
def srgb_code(linear, thresholds: ti.template(), start: ti.template()):
    c = ti.min(ti.max(linear, f32(0.0)), f32(1.0))
    code = start[ti.min(ti.cast(c * f32(SRGB_BINS), ti.i32), SRGB_BINS - 1)]
    return code + ti.select(thresholds[code + 1] <= c, 1, 0)


@ti.kernel
def shade(keys: ti.types.ndarray(dtype=ti.i64, ndim=2), shadow_keys: ti.types.ndarray(dtype=ti.i64, ndim=2),
          points: F32Arr2, normals: F32Arr2, faces: ti.types.ndarray(dtype=ti.i32, ndim=2), albedo: F32Arr2,
          flat: ti.types.ndarray(dtype=ti.i32, ndim=1), thresholds: ti.types.ndarray(dtype=ti.f32, ndim=1),
          start: ti.types.ndarray(dtype=ti.i32, ndim=1), rgb: ti.types.ndarray(dtype=ti.u8, ndim=3), samples: ti.i32,
          cam: ViewArg, lights: LightsArg, shadow: ShadowArg, scene: SceneArg, rest: F32Arr2,
          face_look: ti.types.ndarray(dtype=ti.i32, ndim=1), face_size: ti.types.ndarray(dtype=ti.f32, ndim=1),
          looks: F32Arr2, fields: F32Arr2, has_fields: ti.i32,
          use_looks: ti.template()):
    """One thread per output pixel: shade its samples x samples key-buffer samples, box-filter them
    in linear space, write the 8-bit sRGB code. Faces with face_look >= 0 are drawn in the look of
    that row of `looks` at their rest positions (albedo is then the fragment's tint; face_size its
    fragment's size relative to its material's largest, render.renderer.relative_sizes); `fields`
    holds the supplied rest-space field per key-buffer sample when has_fields. `use_looks` (0 or
    1) picks the kernel instance: frames without looks run one that has no look code in it."""
    for y, x in ti.ndrange(rgb.shape[0], rgb.shape[1]):
        total = vec3(0.0, 0.0, 0.0)
        for sy, sx in ti.ndrange(samples, samples):
            total += sample_colour(keys, shadow_keys, points, normals, faces, albedo, flat, rest, face_look, face_size,
                                   looks, fields, has_fields, cam, lights, shadow, scene, y * samples + sy,
                                   x * samples + sx, use_looks)
        linear = total / f32(samples * samples)
        for ch in ti.static(range(3)):
            rgb[y, x, ch] = ti.cast(srgb_code(linear[ch], thresholds, start), ti.u8)
