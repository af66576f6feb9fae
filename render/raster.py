"""The z-buffer rasteriser: project vertices through a View, then rasterise triangles into a 64-bit
key buffer with atomic_min(depth_bits << 32 | triangle_id). Integer atomics settle visibility in
the same way whatever the thread schedule, so frames are bit-identical run to run; the shading
pass reads the winner per pixel afterwards. Used for the camera (perspective) and for the shadow
map (orthographic along the light).

Everything is ti.f32 on purpose: tests run Taichi with f64 defaults and images must not depend on
that. Under default_fp=f64 a bare float literal is f64 and drags f32 arithmetic up to f64 with it,
so every literal in these kernels is wrapped in ti.f32(...). Kernels take ndarrays, so a new frame
size or triangle count never recompiles them.

Near plane: a triangle with any vertex closer than Camera.near is dropped, not clipped."""

import taichi as ti  # no `from __future__ import annotations`: kernels need real annotation objects

vec2 = ti.types.vector(2, ti.f32)
vec3 = ti.types.vector(3, ti.f32)
ViewArg = ti.types.struct(
    origin=vec3, right=vec3, up=vec3, forward=vec3, scale=ti.f32, cx=ti.f32, cy=ti.f32, near=ti.f32,
    perspective=ti.i32)

EMPTY_KEY = (1 << 63) - 1  # no triangle: larger than any depth<<32|id since depth bits < 2**31
BEHIND = -1.0  # screen[i, 2] of a vertex closer than the near plane: its triangles are dropped
HALF = 0.5  # pixel centres
COVER_EPS = 1e-6  # barycentric slack: pixel centres on a shared edge go to both triangles, never neither


@ti.func
def to_view(view, p):
    d = p - view.origin
    return vec3(d.dot(view.right), d.dot(view.up), d.dot(view.forward))


@ti.func
def to_screen(view, p):
    """(sx, sy, q): pixel coordinates and the quantity that is linear in screen space (1/z for a
    perspective view, z for an orthographic one); q = BEHIND closer than the near plane."""
    v = to_view(view, p)
    out = vec3(0.0, 0.0, BEHIND)  # typed constructor: stays f32
    if view.perspective:
        if v.z > view.near:
            out = vec3(view.cx + view.scale * v.x / v.z, view.cy - view.scale * v.y / v.z, ti.f32(1.0) / v.z)
    else:
        out = vec3(view.cx + view.scale * v.x, view.cy - view.scale * v.y, v.z)
    return out


@ti.func
def depth_key(depth, triangle):
    """Non-negative f32 bit patterns order like the floats, so the integer min is the nearest."""
    return (ti.cast(ti.bit_cast(ti.max(depth, ti.f32(0.0)), ti.u32), ti.i64) << 32) | ti.cast(triangle, ti.i64)


@ti.func
def key_depth(key):
    return ti.bit_cast(ti.cast(key >> 32, ti.u32), ti.f32)


@ti.func
def key_triangle(key):
    return ti.cast(key & ti.i64(0xFFFFFFFF), ti.i32)


@ti.kernel
def project(points: ti.types.ndarray(dtype=ti.f32, ndim=2), screen: ti.types.ndarray(dtype=ti.f32, ndim=2),
            view: ViewArg):
    for i in range(points.shape[0]):
        s = to_screen(view, vec3(points[i, 0], points[i, 1], points[i, 2]))
        for c in ti.static(range(3)):
            screen[i, c] = s[c]


@ti.kernel
def fill_i64(target: ti.types.ndarray(dtype=ti.i64, ndim=2), value: ti.i64):
    """Clears key buffers (value EMPTY_KEY) and fixed-point sums (0)."""
    for i, j in target:
        target[i, j] = value


@ti.func
def edge(a, b, p):
    """Twice the signed area of (a, b, p): positive when p is left of a->b in pixel coordinates."""
    return (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x)


@ti.kernel
def rasterise(screen: ti.types.ndarray(dtype=ti.f32, ndim=2), faces: ti.types.ndarray(dtype=ti.i32, ndim=2),
              keys: ti.types.ndarray(dtype=ti.i64, ndim=2), perspective: ti.i32):
    """One thread per triangle walks its clipped bounding box. No back-face culling: fragments
    can be open near cracks, so both windings are rasterised."""
    height, width = keys.shape[0], keys.shape[1]
    for t in range(faces.shape[0]):
        ia, ib, ic = faces[t, 0], faces[t, 1], faces[t, 2]
        a = vec2(screen[ia, 0], screen[ia, 1])
        b = vec2(screen[ib, 0], screen[ib, 1])
        c = vec2(screen[ic, 0], screen[ic, 1])
        qa, qb, qc = screen[ia, 2], screen[ib, 2], screen[ic, 2]
        area = edge(a, b, c)
        if ti.min(qa, qb, qc) >= ti.f32(0.0) and ti.abs(area) > ti.f32(1e-12):
            inv_area = ti.f32(1.0) / area
            x0 = ti.max(ti.cast(ti.ceil(ti.min(a.x, b.x, c.x) - ti.f32(HALF)), ti.i32), 0)
            x1 = ti.min(ti.cast(ti.floor(ti.max(a.x, b.x, c.x) - ti.f32(HALF)), ti.i32), width - 1)
            y0 = ti.max(ti.cast(ti.ceil(ti.min(a.y, b.y, c.y) - ti.f32(HALF)), ti.i32), 0)
            y1 = ti.min(ti.cast(ti.floor(ti.max(a.y, b.y, c.y) - ti.f32(HALF)), ti.i32), height - 1)
            for y in range(y0, y1 + 1):
                for x in range(x0, x1 + 1):
                    p = vec2(ti.cast(x, ti.f32) + ti.f32(HALF), ti.cast(y, ti.f32) + ti.f32(HALF))
                    wa = edge(b, c, p) * inv_area
                    wb = edge(c, a, p) * inv_area
                    wc = ti.f32(1.0) - wa - wb
                    if wa >= -ti.f32(COVER_EPS) and wb >= -ti.f32(COVER_EPS) and wc >= -ti.f32(COVER_EPS):
                        q = wa * qa + wb * qb + wc * qc
                        depth = q
                        if perspective:
                            depth = ti.f32(1.0) / q  # view z: 1/z is what interpolates linearly on screen
                        ti.atomic_min(keys[y, x], depth_key(depth, t))
