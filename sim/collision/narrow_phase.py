"""The narrow phase of the pair search: the exact closest point of a triangle to a point, their
distance, and whether a triangle faces a direction (ti.funcs; sim.collision.host_pairs has the
same arithmetic in numpy)."""
import taichi as ti

vec3 = ti.math.vec3


@ti.func
def closest_point(p, a, b, c):
    """Barycentric coordinates of the point of triangle (a, b, c) closest to p, by the Voronoi
    region of p; the regions in the order sim.collision.host_pairs.closest_points lets them win (vertex
    A, B, C, edge AB, AC, BC, the face), with its arithmetic, so both agree bit for bit."""
    # Ericson 2005, Real-Time Collision Detection, 5.1.5
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = ab.dot(ap), ac.dot(ap)
    bp = p - b
    d3, d4 = ab.dot(bp), ac.dot(bp)
    cp = p - c
    d5, d6 = ab.dot(cp), ac.dot(cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    bary = vec3(0.0)
    if d1 <= 0 and d2 <= 0:
        bary = vec3(1.0, 0.0, 0.0)
    elif d3 >= 0 and d4 <= d3:
        bary = vec3(0.0, 1.0, 0.0)
    elif d6 >= 0 and d5 <= d6:
        bary = vec3(0.0, 0.0, 1.0)
    elif vc <= 0 and d1 >= 0 and d3 <= 0:
        t = d1 / (d1 - d3)
        bary = vec3(1.0 - t, t, 0.0)
    elif vb <= 0 and d2 >= 0 and d6 <= 0:
        t = d2 / (d2 - d6)
        bary = vec3(1.0 - t, 0.0, t)
    elif d4 - d3 >= 0 and d5 - d6 >= 0 and va <= 0:
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        bary = vec3(0.0, 1.0 - t, t)
    else:
        denom = va + vb + vc
        v, w = vb / denom, vc / denom
        bary = vec3(1.0 - v - w, v, w)
    return bary


@ti.func
def point_triangle_distance(p, a, b, c, bary):
    """|p - q|, q the point of barycentric coordinates `bary` on (a, b, c)."""
    q = bary[0] * a + bary[1] * b + bary[2] * c
    return (p - q).norm()


@ti.func
def facing(a, b, c, n):
    """How squarely triangle abc faces a node whose crack normal is n: its unit normal's
    component along n (sim.collision.host_pairs.facing)."""
    normal = (b - a).cross(c - a)
    length = normal.norm()
    out = 0.0
    if length > 0:
        out = (normal / length).dot(n)
    return out
