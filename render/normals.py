"""Smooth vertex normals on the device: area-weighted face normals summed per vertex in fixed point
with integer atomics. Integer sums do not depend on the order the threads add in, so the normals
are bit-identical run to run (float atomics would not be), with no host-side incidence lists."""
import taichi as ti  # no `from __future__ import annotations`: kernels need real annotation objects

from fissure.render.raster import vec3

FIXED_POINT_BITS = 40  # a face of the scene's squared size maps to 2**40: 2**23 faces per vertex fit in i64


@ti.kernel
def accumulate(points: ti.types.ndarray(dtype=ti.f32, ndim=2), faces: ti.types.ndarray(dtype=ti.i32, ndim=2),
               sums: ti.types.ndarray(dtype=ti.i64, ndim=2), scale: ti.f32):
    """sums[v] += round(scale * (b - a) x (c - a)) for every corner v of every face; sums zeroed."""
    for t in range(faces.shape[0]):
        a = vec3(points[faces[t, 0], 0], points[faces[t, 0], 1], points[faces[t, 0], 2])
        b = vec3(points[faces[t, 1], 0], points[faces[t, 1], 1], points[faces[t, 1], 2])
        c = vec3(points[faces[t, 2], 0], points[faces[t, 2], 1], points[faces[t, 2], 2])
        n = (b - a).cross(c - a) * scale
        for corner in ti.static(range(3)):
            for k in ti.static(range(3)):
                ti.atomic_add(sums[faces[t, corner], k], ti.cast(ti.round(n[k]), ti.i64))


@ti.kernel
def finish(sums: ti.types.ndarray(dtype=ti.i64, ndim=2), normals: ti.types.ndarray(dtype=ti.f32, ndim=2),
           count: ti.i32):
    """Unit normals from the sums (up, for a vertex whose faces cancel or vanish)."""
    for v in range(count):
        n = vec3(ti.cast(sums[v, 0], ti.f32), ti.cast(sums[v, 1], ti.f32), ti.cast(sums[v, 2], ti.f32))
        length = ti.sqrt(n.dot(n))
        unit = vec3(0.0, 1.0, 0.0)
        if length > ti.f32(0.0):
            unit = n / length
        for k in ti.static(range(3)):
            normals[v, k] = unit[k]

