"""Lattice noise for the solid textures (render.texture): value noise, its octave sum and
cellular (Worley) noise over an integer lattice, each lattice point's value a 32-bit integer hash
of its coordinates and a seed: the same on every run and every machine, with no random state. As
in raster.py and shade.py, everything is ti.f32 and every float literal is wrapped."""

import taichi as ti  # no `from __future__ import annotations`: kernels need real annotation objects

from fissure.render.raster import vec3

INV_2_24 = 1.0 / 16777216.0
# each octave of fbm: its own seed (a prime stride, so octaves of nearby seeds do not coincide)
# and its lattice shifted off the previous one's, so no octave's lattice points line up with another's
FBM_SEED_STRIDE = 7919
FBM_SHIFT_X, FBM_SHIFT_Y, FBM_SHIFT_Z = 17.3, -9.1, 5.7
FBM_LACUNARITY, FBM_GAIN = 2.0, 0.5
# nearest-point search start: farther than any feature point of the 27 cells can be (< sqrt(12))
CELLS_FAR = 9.0
# hash salts: the three coordinates of a cell's feature point and its mark are independent hashes
CELLS_SALT_Y, CELLS_SALT_Z, CELLS_SALT_MARK = 0x9E37, 0x85EB, 0xC2B2


@ti.func
def f32(x):
    return ti.cast(x, ti.f32)


@ti.func
def mix(a, b, t):
    return a + (b - a) * t


@ti.func
def hash3(i, j, k, seed):
    """A well-mixed u32 of three i32 lattice coordinates and a u32 seed."""
    h = ti.bit_cast(i, ti.u32) * ti.u32(0x8DA6B343)
    h ^= ti.bit_cast(j, ti.u32) * ti.u32(0xD8163841)
    h ^= ti.bit_cast(k, ti.u32) * ti.u32(0xCB1AB31F)
    h ^= seed * ti.u32(0x27D4EB2F) + ti.u32(0x165667B1)
    h ^= h >> ti.u32(16)
    h *= ti.u32(0x7FEB352D)
    h ^= h >> ti.u32(15)
    h *= ti.u32(0x846CA68B)
    h ^= h >> ti.u32(16)
    return h


@ti.func
def unit_of(h):
    """u32 -> [0, 1) from its top 24 bits."""
    return f32(h >> ti.u32(8)) * f32(INV_2_24)


@ti.func
def smooth(e0, e1, x):
    """smoothstep; a step at e0 when e1 <= e0."""
    out = f32(0.0)
    if e1 > e0:
        t = ti.min(ti.max((x - e0) / (e1 - e0), f32(0.0)), f32(1.0))
        out = t * t * (f32(3.0) - f32(2.0) * t)
    else:
        out = ti.select(x >= e0, f32(1.0), f32(0.0))
    return out


@ti.func
def value_noise(p, seed):
    """Smoothly interpolated lattice values in [0, 1)."""
    fl = ti.floor(p)
    f = p - fl
    s = f * f * (f32(3.0) - f32(2.0) * f)
    ix, iy, iz = ti.cast(fl.x, ti.i32), ti.cast(fl.y, ti.i32), ti.cast(fl.z, ti.i32)
    acc = f32(0.0)
    for c in range(8):  # a loop, not unrolled: keeps the shading kernel quick to compile
        ox, oy, oz = (c >> 2) & 1, (c >> 1) & 1, c & 1
        wx = f32(1 - ox) + f32(2 * ox - 1) * s.x  # s.x at the upper corner, 1 - s.x at the lower
        wy = f32(1 - oy) + f32(2 * oy - 1) * s.y
        wz = f32(1 - oz) + f32(2 * oz - 1) * s.z
        acc += wx * wy * wz * unit_of(hash3(ix + ox, iy + oy, iz + oz, seed))
    return acc


@ti.func
def fbm(p, seed, octaves):
    """Octaves of value noise, each FBM_LACUNARITY times the frequency and FBM_GAIN times the
    amplitude of the last; in [0, 1)."""
    total, norm, amp, q = f32(0.0), f32(0.0), f32(1.0), p
    for o in range(octaves):
        total += amp * value_noise(q, seed + ti.u32(FBM_SEED_STRIDE) * ti.cast(o, ti.u32))
        norm += amp
        amp *= f32(FBM_GAIN)
        q = q * f32(FBM_LACUNARITY) + vec3(f32(FBM_SHIFT_X), f32(FBM_SHIFT_Y), f32(FBM_SHIFT_Z))
    return total / norm


@ti.func
def cells(p, seed, density):
    """Cellular noise: (distance from p to the nearest feature point, in cell units; the same over
    only the cells whose hash falls below `density`). One feature point per lattice cell."""
    fl = ti.floor(p)
    ix, iy, iz = ti.cast(fl.x, ti.i32), ti.cast(fl.y, ti.i32), ti.cast(fl.z, ti.i32)
    best, best_marked = f32(CELLS_FAR), f32(CELLS_FAR)
    for n in range(27):
        dx, dy, dz = n // 9 - 1, (n // 3) % 3 - 1, n % 3 - 1
        h = hash3(ix + dx, iy + dy, iz + dz, seed)
        g = hash3(ix + dx, iy + dy, iz + dz, seed + ti.u32(CELLS_SALT_Y))
        point = vec3(f32(ix + dx) + unit_of(h), f32(iy + dy) + unit_of(g),
                     f32(iz + dz) + unit_of(hash3(ix + dx, iy + dy, iz + dz, seed + ti.u32(CELLS_SALT_Z))))
        d = (point - p).norm()
        best = ti.min(best, d)
        if unit_of(hash3(iz + dz, ix + dx, iy + dy, seed + ti.u32(CELLS_SALT_MARK))) < density:
            best_marked = ti.min(best_marked, d)
    return vec3(best, best_marked, f32(0.0))
