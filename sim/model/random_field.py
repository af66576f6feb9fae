"""Weibull random fields of a material property, optionally spatially correlated.

Shared by the LDEM (fracture energy per bar, Kosteski et al. 2024 Sec. 4.2) and the tet model (per-edge
strength factors, impurities). A field is a *translation* field: a standard-normal Gaussian field
g(x) is mapped point by point through u = Phi(g) and the Weibull inverse CDF (Kosteski et al. 2024 eq. 17).
Because the map is applied per point, every point (every bar, when the points are bar midpoints)
has exactly the Weibull marginal with the requested mean and CV; the CV therefore holds *per
point / per bar* over the ensemble of fields. Inside one realisation of a correlated field the
sample CV is lower when the domain spans few correlation lengths.

Correlation: rho(r) = exp(-(r / Lc)^2) (squared exponential; smooth fields like Kosteski et al. 2024 Fig. 4).
Below the point spacing a correlation length means nothing resolvable, so such fields are drawn
independent per point (Kosteski et al. 2024 Sec. 5.1: Lc = 1.5 mm < module length -> independent bars).
"""
from __future__ import annotations

import math

import numpy as np

# Largest FFT grid (cells) before the grid is coarsened; ~16 M cells is ~0.4 GB of work arrays.
MAX_GRID_CELLS = 1 << 24
# FFT grid spacing as a fraction of Lc; nearest-node sampling then misplaces a point by <= Lc/12.
GRID_PER_LC = 6
SPECTRAL_WAVES = 256
METHODS = ("auto", "independent", "fft", "spectral", "poles")
# the pole grid (method "poles") is spaced Lc; below this fraction of the points' module it is refused
# (Lc = 1.5 mm at the LDEM's 5 mm module, the smallest the LDEM group ran it with, is let through)
POLES_MIN_LC = 0.3


def weibull_scale_shape(mean: float, cv: float) -> tuple[float, float]:
    """(beta, gamma) of the Weibull law with this mean and coefficient of variation (Kosteski et al. 2024
    Table 1: mean = beta Gamma(1 + 1/gamma), sd = beta sqrt(Gamma(1 + 2/gamma) - Gamma^2(1 + 1/gamma)))."""
    if not (mean > 0 and cv > 0):
        raise ValueError(f"weibull_scale_shape(mean={mean}, cv={cv}): both must be positive")

    def cv_of(gamma: float) -> float:  # Kosteski et al. 2024 Table 1, sd / mean
        ratio = math.exp(math.lgamma(1 + 2 / gamma) - 2 * math.lgamma(1 + 1 / gamma))
        return math.sqrt(max(ratio - 1.0, 0.0))

    lo, hi = 0.02, 1000.0  # cv_of decreases monotonically in gamma
    if not cv_of(hi) < cv < cv_of(lo):
        raise ValueError(f"weibull_scale_shape: cv = {cv} outside the range a Weibull law can take")
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        if cv_of(mid) > cv:
            lo = mid
        else:
            hi = mid
    gamma = math.sqrt(lo * hi)
    beta = mean / math.gamma(1 + 1 / gamma)
    return beta, gamma


def weibull_shape_scale_from_shape(mean: float, shape: float) -> tuple[float, float]:
    """(beta, gamma) for a given shape gamma and mean (Kosteski et al. 2024 Table 1, mean formula)."""
    if not (mean > 0 and shape > 0):
        raise ValueError(f"weibull: mean = {mean}, shape = {shape}: both must be positive")
    return mean / math.gamma(1 + 1 / shape), float(shape)


def weibull_from_uniform(u, beta: float, gamma: float) -> np.ndarray:
    """X = beta (-ln(1 - r))^(1/gamma), r uniform in [0, 1) (Kosteski et al. 2024 eq. 17)."""
    u = np.asarray(u, dtype=np.float64)
    return beta * (-np.log1p(-u)) ** (1.0 / gamma)


def _weibull_from_gaussian(g: np.ndarray, beta: float, gamma: float) -> np.ndarray:
    """eq. 17 with r = Phi(g); -ln(1 - r) is formed from whichever tail is small, so neither tail
    loses digits (1 - Phi(g) = erfc(g / sqrt 2) / 2)."""
    erfc = np.frompyfunc(math.erfc, 1, 1)
    g = np.asarray(g, dtype=np.float64)
    upper = 0.5 * erfc(g / math.sqrt(2.0)).astype(np.float64)  # 1 - r
    lower = 0.5 * erfc(-g / math.sqrt(2.0)).astype(np.float64)  # r
    minus_log = np.where(g > 0, -np.log(np.maximum(upper, 1e-300)), -np.log1p(-np.minimum(lower, 0.5)))
    return beta * minus_log ** (1.0 / gamma)


def point_spacing(points: np.ndarray, sample: int = 2048, seed: int = 12345) -> float:
    """Median nearest-neighbour distance of a point set, from a fixed subsample of query points
    (cell hashing, numpy only). 0 for fewer than two distinct points."""
    pts = np.asarray(points, dtype=np.float64)
    n = len(pts)
    if n < 2:
        return 0.0
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    extent = hi - lo
    used = extent > 1e-12 * max(float(extent.max()), 1e-300)
    if not used.any():
        return 0.0
    cell = float(np.prod(extent[used]) / n) ** (1.0 / used.sum())
    cell = max(cell, 1e-12 * float(extent.max()))
    dims = np.maximum(np.floor(extent / cell).astype(np.int64) + 1, 1)
    ijk = np.minimum(((pts - lo) / cell).astype(np.int64), dims - 1)
    key = (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]
    order = np.argsort(key, kind="stable")
    skey = key[order]
    rng = np.random.default_rng(seed)
    queries = rng.choice(n, size=min(sample, n), replace=False) if n > sample else np.arange(n)
    offs = np.array([(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)])
    nearest = []
    for q in queries:
        nb = ijk[q] + offs
        ok = np.all((nb >= 0) & (nb < dims), axis=1)
        nb = nb[ok]
        keys = (nb[:, 0] * dims[1] + nb[:, 1]) * dims[2] + nb[:, 2]
        start = np.searchsorted(skey, keys, "left")
        stop = np.searchsorted(skey, keys, "right")
        cand = np.concatenate([order[s:e] for s, e in zip(start, stop)])
        d = np.linalg.norm(pts[cand] - pts[q], axis=1)
        d = d[d > 0]
        nearest.append(d.min() if len(d) else cell)
    return float(np.median(nearest))


def _fft_gaussian(pts: np.ndarray, corr_length: float, rng: np.random.Generator) -> np.ndarray:
    """Unit-variance Gaussian field with rho(r) = exp(-(r/Lc)^2): white noise on a periodic grid
    convolved with the kernel exp(-2 r^2 / Lc^2) (whose autocorrelation is rho), the grid padded by
    4 Lc so no two points share noise through the wrap; points take their nearest grid value."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = hi - lo + 4.0 * corr_length
    h = corr_length / GRID_PER_LC
    while np.prod(np.floor(span / h) + 1) > MAX_GRID_CELLS:
        h *= 1.25
    shape = tuple(int(s) for s in np.floor(span / h).astype(np.int64) + 1)
    # A frequency axis per dimension; the kernel's spectrum is exp(-k^2 Lc^2 / 8).
    ks = [2 * np.pi * np.fft.fftfreq(n, d=h) for n in shape[:-1]] + [2 * np.pi * np.fft.rfftfreq(shape[-1], d=h)]
    k2 = ks[0][:, None, None] ** 2 + ks[1][None, :, None] ** 2 + ks[2][None, None, :] ** 2
    amplitude = np.exp(-k2 * corr_length**2 / 8.0)
    noise = rng.standard_normal(shape)
    field = np.fft.irfftn(np.fft.rfftn(noise) * amplitude, s=shape, axes=(0, 1, 2))
    kernel = np.fft.irfftn(amplitude, s=shape, axes=(0, 1, 2))  # the real-space kernel; its energy is var(field)
    field /= math.sqrt(float(np.sum(kernel * kernel)))
    idx = np.rint((pts - lo + 2.0 * corr_length) / h).astype(np.int64)
    idx = np.clip(idx, 0, np.array(shape) - 1)
    return field[idx[:, 0], idx[:, 1], idx[:, 2]]


def _spectral_gaussian(pts: np.ndarray, corr_length: float, rng: np.random.Generator) -> np.ndarray:
    """Spectral representation (Shinozuka & Deodatis, Kosteski et al. 2024 ref. 47): a sum of cosines whose
    wave vectors are drawn from the spectral density of rho (normal, variance 2/Lc^2 per axis) and
    whose phases are uniform; Gaussian only in the limit of many waves."""
    waves = rng.normal(0.0, math.sqrt(2.0) / corr_length, size=(SPECTRAL_WAVES, 3))
    phases = rng.uniform(0.0, 2 * np.pi, size=SPECTRAL_WAVES)
    out = np.zeros(len(pts))
    for start in range(0, SPECTRAL_WAVES, 32):
        arg = pts @ waves[start : start + 32].T + phases[start : start + 32]
        out += np.cos(arg).sum(axis=1)
    return out * math.sqrt(2.0 / SPECTRAL_WAVES)


def _as_points(points) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] not in (1, 2, 3):
        raise ValueError(f"points: shape {pts.shape}: expected (n, 3)")
    if pts.shape[1] < 3:
        pts = np.hstack([pts, np.zeros((len(pts), 3 - pts.shape[1]))])
    if not np.all(np.isfinite(pts)):
        raise ValueError("points: contain NaN or infinity")
    return pts


def resolved(points, corr_length: float, spacing: float | None = None) -> bool:
    """Whether a correlation length is resolvable on these points (>= their spacing)."""
    if corr_length <= 0:
        return False
    spacing = point_spacing(points) if spacing is None else spacing
    return corr_length >= spacing


def gaussian_field(points, corr_length: float, seed: int, *, method: str = "auto",
                   spacing: float | None = None) -> np.ndarray:
    """Standard-normal field at `points` (n x 3), correlated as exp(-(r/Lc)^2).

    method: "auto" (independent when Lc <= 0 or Lc < the point spacing, else "fft"),
    "independent", "fft" (grid convolution, exact Gaussian marginals) or "spectral" (sum of
    cosines). `spacing` overrides the estimated median nearest-neighbour distance."""
    if method not in METHODS:
        raise ValueError(f"method = {method!r}: expected one of {', '.join(METHODS)}")
    pts = _as_points(points)
    rng = np.random.default_rng(seed)
    if method == "auto":
        method = "fft" if resolved(pts, corr_length, spacing) else "independent"
    if method == "poles":
        raise ValueError("method 'poles' makes Weibull values directly (weibull_field), not a Gaussian field")
    if method != "independent" and corr_length <= 0:
        raise ValueError(f"corr_length = {corr_length}: method {method!r} needs a positive length")
    if method == "independent" or len(pts) == 0:
        return rng.standard_normal(len(pts))
    if method == "fft":
        return _fft_gaussian(pts, float(corr_length), rng)
    return _spectral_gaussian(pts, float(corr_length), rng)


def weibull_field(points, mean: float, *, cv: float | None = None, shape: float | None = None,
                  corr_length: float = 0.0, seed: int = 0, method: str = "auto",
                  spacing: float | None = None) -> np.ndarray:
    """Weibull-distributed values at `points` with the given mean and exactly one of cv / shape;
    correlated over `corr_length` through the translation u = Phi(g) -> eq. 17 (Kosteski et al. 2024)."""
    if (cv is None) == (shape is None):
        raise ValueError("weibull_field: give exactly one of cv= or shape=")
    beta, gamma = weibull_scale_shape(mean, cv) if cv is not None else weibull_shape_scale_from_shape(mean, shape)
    pts = _as_points(points)
    if method not in METHODS:
        raise ValueError(f"method = {method!r}: expected one of {', '.join(METHODS)}")
    if method == "auto":
        method = "fft" if resolved(pts, corr_length, spacing) else "independent"
    if method == "poles":
        return pole_field(pts, beta, gamma, corr_length, seed, spacing)
    if method == "independent":
        # eq. 17 with its uniform r drawn directly; same law as Phi of an independent normal.
        return weibull_from_uniform(np.random.default_rng(seed).random(len(pts)), beta, gamma)
    return _weibull_from_gaussian(gaussian_field(pts, corr_length, seed, method=method), beta, gamma)


def pole_weights(pts: np.ndarray, corr_length: float) -> tuple[np.ndarray, np.ndarray, tuple]:
    """(pole indices [n, 8] into a grid of `shape` (C order), trilinear weights [n, 8], shape) of
    every point in the regular pole grid spaced `corr_length` from the points' lower corner."""
    lo = pts.min(axis=0)
    rel = (pts - lo) / corr_length
    shape = tuple(int(s) for s in np.floor(rel.max(axis=0)).astype(np.int64) + 2)
    base = np.minimum(np.floor(rel).astype(np.int64), np.array(shape) - 2)
    t = rel - base
    ids, weights = [], []
    for corner in range(8):
        bits = np.array([(corner >> 2) & 1, (corner >> 1) & 1, corner & 1])
        ijk = base + bits
        ids.append(np.ravel_multi_index(ijk.T, shape))
        weights.append(np.prod(np.where(bits == 1, t, 1.0 - t), axis=1))
    return np.stack(ids, axis=1), np.stack(weights, axis=1), shape


def pole_field(pts: np.ndarray, beta: float, gamma: float, corr_length: float, seed: int,
               spacing: float | None = None) -> np.ndarray:
    """The LDEM group's construction (their public code, BNRT-Public/DEM): independent Weibull
    values at the poles of a regular grid spaced Lc over the points' bounding box, interpolated
    trilinearly to each point. The mean is the Weibull mean everywhere; a point's CV is the
    Weibull CV times sqrt(sum of its squared weights) (1 at a pole, (2/3)^(3/2) = 0.54 averaged
    over a cell), and two points are correlated only through the poles they share (none beyond
    2 Lc along any axis). Lc below POLES_MIN_LC of the points' module (their spacing) is refused:
    poles closer than that would make bars within a module independent while the grid claims a
    correlation."""
    spacing = point_spacing(pts) if spacing is None else spacing
    if not corr_length >= POLES_MIN_LC * spacing or corr_length <= 0:
        raise ValueError(f"corr_length = {corr_length:g}: the pole grid needs at least {POLES_MIN_LC:g} of the "
                         f"module ({POLES_MIN_LC * spacing:.3g})")
    ids, weights, shape = pole_weights(pts, float(corr_length))
    poles = weibull_from_uniform(np.random.default_rng(seed).random(int(np.prod(shape))), beta, gamma)
    return np.sum(weights * poles[ids], axis=1)
