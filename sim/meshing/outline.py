"""2D outlines (closed polygons) for extruded shapes: signed distance, area, perimeter, and the
check that a polygon is simple. An outline is a list of loops, each an [k, 2] array of points
(the last joined to the first); a point is inside when it is inside an odd number of loops, so
a loop inside another is a hole."""
from __future__ import annotations

import numpy as np

_CHUNK = 4096  # points per block of the point x segment distance table


def segments(loops) -> tuple[np.ndarray, np.ndarray]:
    """The (start, end) points [s, 2] of every edge of every loop."""
    starts = [np.asarray(p, dtype=np.float64) for p in loops]
    return np.concatenate(starts), np.concatenate([np.roll(p, -1, axis=0) for p in starts])


def signed_distance(points: np.ndarray, loops) -> np.ndarray:
    """Exact signed distance (negative inside) from 2D points to the outline: the distance to
    the nearest edge, its sign from the even-odd crossing count of a ray along +x."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    a, b = segments(loops)
    ab = b - a
    ab2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    out = np.empty(len(p))
    for lo in range(0, len(p), _CHUNK):
        q = p[lo:lo + _CHUNK, None, :]
        t = np.clip(np.einsum("pij,ij->pi", q - a, ab) / ab2, 0.0, 1.0)
        d2 = np.sum((q - (a + t[..., None] * ab)) ** 2, axis=2).min(axis=1)
        y = q[..., 1]
        straddle = (a[:, 1] > y) != (b[:, 1] > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = a[:, 0] + (y - a[:, 1]) * ab[:, 0] / ab[:, 1]
        inside = (np.count_nonzero(straddle & (q[..., 0] < x_cross), axis=1) % 2) == 1
        out[lo:lo + _CHUNK] = np.where(inside, -1.0, 1.0) * np.sqrt(d2)
    return out


def loop_area(loop) -> float:
    """Signed area (shoelace; positive counter-clockwise)."""
    p = np.asarray(loop, dtype=np.float64)
    q = np.roll(p, -1, axis=0)
    return 0.5 * float(np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]))


def area(loops) -> float:
    """Area inside the outline (holes subtracted: loops must not cross, see problem())."""
    signs = _nesting_signs(loops)
    return float(sum(s * abs(loop_area(p)) for s, p in zip(signs, loops)))


def perimeter(loops) -> float:
    a, b = segments(loops)
    return float(np.linalg.norm(b - a, axis=1).sum())


def _nesting_signs(loops) -> list[int]:
    """+1 for a loop inside an even number of the others (an outer boundary), -1 for a hole."""
    signs = []
    for i, p in enumerate(loops):
        others = [q for j, q in enumerate(loops) if j != i]
        depth = 0 if not others else int(np.count_nonzero(
            [signed_distance(np.asarray(p[:1]), [q])[0] < 0 for q in others]))
        signs.append(1 if depth % 2 == 0 else -1)
    return signs


def bounds(loops) -> tuple[np.ndarray, np.ndarray]:
    p = np.concatenate([np.asarray(q, dtype=np.float64) for q in loops])
    return p.min(axis=0), p.max(axis=0)


def problem(loops) -> str | None:
    """Why the outline cannot be extruded (fewer than 3 points, a repeated point, zero area,
    edges that cross or touch), or None."""
    for i, p in enumerate(loops):
        p = np.asarray(p, dtype=np.float64)
        which = f"loop {i}: " if len(loops) > 1 else ""
        if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
            return f"{which}needs at least 3 points [x, y]"
        if not np.all(np.isfinite(p)):
            return f"{which}has a non-finite coordinate"
        if np.any(np.all(p == np.roll(p, -1, axis=0), axis=1)):
            return f"{which}repeats a point"
        if abs(loop_area(p)) <= 1e-12 * float(np.ptp(p, axis=0).max()) ** 2:
            return f"{which}encloses no area"
    a, b = segments(loops)
    crossing = _first_crossing(a, b, _edge_neighbours(loops))
    if crossing is not None:
        i, j = crossing
        return f"edges {i} and {j} cross or touch (near {_point_text((a[i] + b[i]) / 2)}): the outline must be simple"
    return None


def _point_text(p) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in p) + "]"


def _edge_neighbours(loops) -> tuple[np.ndarray, np.ndarray]:
    """For every edge, the index of the next and the previous edge of its loop."""
    nxt, prv, offset = [], [], 0
    for p in loops:
        k = np.arange(len(p)) + offset
        nxt.append(np.roll(k, -1))
        prv.append(np.roll(k, 1))
        offset += len(p)
    return np.concatenate(nxt), np.concatenate(prv)


def _orient(p, q, r):
    return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])


def _first_crossing(a, b, neighbours) -> tuple[int, int] | None:
    """The first pair of non-adjacent edges that intersect (closed segments), or None."""
    nxt, prv = neighbours
    n = len(a)
    for lo in range(0, n, 256):
        i = np.arange(lo, min(n, lo + 256))[:, None]
        j = np.arange(n)[None, :]
        pi, qi, pj, qj = a[i], b[i], a[j], b[j]
        o1, o2 = _orient(pi, qi, pj), _orient(pi, qi, qj)
        o3, o4 = _orient(pj, qj, pi), _orient(pj, qj, qi)
        proper = (o1 * o2 <= 0) & (o3 * o4 <= 0)
        lo_i, hi_i = np.minimum(pi, qi), np.maximum(pi, qi)
        lo_j, hi_j = np.minimum(pj, qj), np.maximum(pj, qj)
        boxes = np.all((lo_i <= hi_j) & (lo_j <= hi_i), axis=2)
        hit = proper & boxes & (j > i) & (j != nxt[i]) & (j != prv[i])
        if hit.any():
            r, c = np.argwhere(hit)[0]
            return int(i[r, 0]), int(c)
    return None
