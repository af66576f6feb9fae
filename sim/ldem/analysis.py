"""What a run and a size sweep report (Kosteski et al. 2024 Sec. 5.1, 6.1): sigma_u, eps_u, eps_c, energies at
the peak per unit area, and the log-log least-squares fractal exponents (Kosteski et al. 2024 eqs. 1-9)."""
from __future__ import annotations

import math

import numpy as np

FIGURES = ("sigma_u_MPa", "eps_u", "eps_c", "EK_peak", "ES_peak", "UD_peak", "W_peak", "G_f")


def _first_drop(x: np.ndarray, y: np.ndarray, start: int, level: float) -> float:
    """x where y first falls to `level` after index start (linear between samples); NaN if never."""
    after = np.flatnonzero(y[start:] <= level)
    if not len(after):
        return math.nan
    k = start + int(after[0])
    if k == 0 or y[k - 1] == y[k]:
        return float(x[k])
    w = (y[k - 1] - level) / (y[k - 1] - y[k])
    return float(x[k - 1] + w * (x[k] - x[k - 1]))


def peak_metrics(samples: dict, area: float, gauge: float, drop_fraction: float = 0.02,
                 test: str = "tension") -> dict:
    """Figures of one run. Strains are nominal (bending: the rotation delta / (S/2), Kosteski et al. 2024
    eq. 19). Energies at the peak are divided by the cross-section b t [N m / m^2] (Kosteski et al. 2024
    Table 5). G_f: tension and compression by the energy-balance method of Kosteski et al. 2024 Sec. 6.1 (the
    strain energy at the peak), bending the work of the load up to the peak (Sec. 6.2)."""
    stress, nominal, load = samples["stress"], samples["nominal"], samples["load"]
    k = int(np.argmax(stress))
    disp = nominal * gauge
    w_peak = float(np.sum(0.5 * (load[1 : k + 1] + load[:k]) * np.diff(disp[: k + 1]))) / area
    total = samples["EK"] + samples["ES"] + samples["UD"] + samples["W_damp"]
    scale = max(float(np.max(np.abs(samples["W_ext"]))), 1e-300)
    out = dict(
        sigma_u_MPa=float(stress[k]) / 1e6,
        eps_u=float(nominal[k]),
        eps_c=_first_drop(nominal, stress, k, drop_fraction * float(stress[k])),
        EK_peak=float(samples["EK"][k]) / area,
        ES_peak=float(samples["ES"][k]) / area,
        UD_peak=float(samples["UD"][k]) / area,
        W_peak=w_peak,
        W_ext_peak=float(samples["W_ext"][k]) / area,
        W_damp_peak=float(samples["W_damp"][k]) / area,
        load_peak_N=float(load[k]),
        balance_error=float(np.max(np.abs(samples["W_ext"] - total))) / scale,
        peak_index=k,
    )
    out["G_f"] = out["W_peak"] if test == "bending" else out["ES_peak"]
    return out


def size_stats(runs: list[dict], keys=FIGURES) -> dict:
    """Mean and sample standard deviation (ddof = 1) of each figure over the fields of one size."""
    out = {}
    for key in keys:
        vals = np.array([r[key] for r in runs], dtype=np.float64)
        vals = vals[np.isfinite(vals)]
        mean = float(vals.mean()) if len(vals) else math.nan
        sd = float(vals.std(ddof=1)) if len(vals) > 1 else 0.0 if len(vals) else math.nan
        out[key] = dict(mean=mean, sd=sd, n=int(len(vals)))
    return out


def fit_power_law(b, y) -> tuple[float, float]:
    """Least squares of log y = log A + s log b; returns (s, A)."""
    b = np.asarray(b, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    ok = np.isfinite(y) & (y > 0)
    if ok.sum() < 2:
        return math.nan, math.nan
    s, log_a = np.polyfit(np.log(b[ok]), np.log(y[ok]), 1)
    return float(s), float(math.exp(log_a))


def exponents(sizes_mm, sigma_u, eps_u, G_f, test: str = "tension") -> dict:
    """Fractal exponents from the per-size means, b in mm (Kosteski et al. 2024 eqs. 1-3, 8):
    sigma_u = sigma_u* b^-d_sigma, eps_u = eps_u* b^-d_eps (w_u = eps_u b ~ b^(1 - d_eps)),
    G_f = G_f* b^d_G; bending uses the rotation, d_chi, in place of d_eps."""
    s_sig, a_sig = fit_power_law(sizes_mm, sigma_u)
    s_eps, a_eps = fit_power_law(sizes_mm, eps_u)
    s_g, a_g = fit_power_law(sizes_mm, G_f)
    kin = "d_chi" if test == "bending" else "d_eps"
    d_sigma, d_eps, d_g = -s_sig, -s_eps, s_g
    return {
        "d_sigma": d_sigma, kin: d_eps, "d_G": d_g, "d_sum": d_sigma + d_eps + d_g,
        "sigma_u_star": a_sig,  # MPa mm^d_sigma
        "eps_u_star": a_eps,  # (strain or rotation) mm^d_eps
        "G_f_star": a_g,  # N m / m^2 mm^-d_G
        "units": "b in mm; sigma_u* [MPa mm^d_sigma], eps_u* [- mm^d_eps], G_f* [N m/m^2 mm^-d_G]",
    }
