"""The LDEM size-effect study on the app side: one specimen -> summary dict, a sweep of sizes x
fields (optionally in worker processes, each with its own ti.init), and the files they write."""
from __future__ import annotations

import csv
import io
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from multiprocessing import get_context

import numpy as np

from fissure.app.ldem import plots as ldem_plots
from fissure.render import atomic

# Kosteski et al. 2024 Table 5 (tension, Lc = 1.5 mm): b -> sigma_u [MPa], eps_u, eps_c [um/m], E_K, E_S, U_D [N m/m^2]
PAPER_TABLE5 = {
    50: (13.46, 523, 4509, 0.8, 161, 75), 75: (13.52, 456, 2807, 0.8, 232, 104),
    100: (13.42, 433, 2073, 0.9, 290, 126), 150: (13.51, 428, 1418, 0.9, 435, 184),
    200: (13.47, 424, 1067, 1.0, 561, 229), 250: (13.43, 421, 812, 1.0, 682, 272),
    300: (13.39, 412, 615, 0.9, 830, 352), 400: (13.49, 414, 460, 1.0, 1138, 494),
    500: (13.47, 410, 457, 1.5, 1375, 545), 750: (13.46, 402, 429, 2.2, 2019, 793),
}
PAPER_KEYS = ("sigma_u_MPa", "eps_u", "eps_c", "EK_peak", "ES_peak", "UD_peak")
TABLE_KEYS = ("sigma_u_MPa", "eps_u", "eps_c", "EK_peak", "ES_peak", "UD_peak", "G_f", "W_peak")


@dataclass(frozen=True)
class SpecimenSpec:
    test: str
    size: str  # "200" (mm) or a beam name
    lc_mm: float = 1.5
    seed: int = 1
    platens: str = "constrained"
    boundary_area: str = "full"
    mass_rule: str = "paper"
    field_method: str = "auto"
    strain_rate: float | None = None
    damping: float | None = None
    dt_safety: float | None = None
    dt: float | None = None
    top_x: str = "free"
    # stop after the peak at this multiple of its strain, or None: only at the load drop (drop_fraction);
    # POST_PEAK_DEFAULT: the test's own (bending 3, compression 4, tension at the drop)
    post_peak: float | None | str = "default"


def _settings(spec: SpecimenSpec):
    from fissure.sim.ldem.run import RunSettings

    kw = {}
    if spec.damping is not None:
        kw["damping"] = spec.damping
    if spec.dt_safety is not None:
        kw["dt_safety"] = spec.dt_safety
    if spec.dt is not None:
        kw["dt"] = spec.dt
    kw["post_peak_factor"] = POST_PEAK_DEFAULT.get(spec.test) if spec.post_peak == "default" else spec.post_peak
    return RunSettings(**kw)


# a crushed cube may keep a residual load: 4 eps_u; a beam's exponents need the peak only, and its
# tail to the drop is long and costly: 3 phi_u; a tension plate runs to the drop
POST_PEAK_DEFAULT = {"compression": 4.0, "bending": 3.0}


def build_rig(spec: SpecimenSpec):
    from fissure.sim.ldem.rigs import make_rig

    size = spec.size if spec.test == "bending" else float(spec.size)
    return make_rig(spec.test, size, platens=spec.platens, boundary_area=spec.boundary_area,
                    mass_rule=spec.mass_rule, strain_rate=spec.strain_rate, top_x=spec.top_x)


def run_one(spec: SpecimenSpec, progress=None, keep_state: bool = False) -> dict:
    """Run one specimen in this process (Taichi already initialised); returns the summary, the
    curve and, with keep_state, the damage of every bar."""
    import taichi as ti

    from fissure.app.runtime import current
    from fissure.sim.ldem.analysis import peak_metrics
    from fissure.sim.ldem.run import fracture_energy_field, run_specimen

    rig = build_rig(spec)
    settings = _settings(spec)
    t0 = time.perf_counter()
    Gf = fracture_energy_field(rig, spec.lc_mm * 1e-3, spec.seed, spec.field_method)
    field_s = time.perf_counter() - t0
    rec = run_specimen(rig, Gf, settings, progress)
    m = peak_metrics(rec.samples, rig.area, rig.gauge, settings.drop_fraction, rig.test)
    lat = rig.lattice
    rt = current()
    summary = dict(
        test=rig.test, size=rig.size_label, size_mm=rig.size_mm, lc_mm=spec.lc_mm, seed=spec.seed,
        platens=spec.platens if rig.test == "compression" else None,
        modules=list(lat.modules), dof=lat.dof, nodes=lat.n_nodes, bars=lat.n_bars,
        dt=rec.dt, dt_critical=rec.dt_critical, dt_cfl_eq12=lat.material.dt_cfl, steps=rec.steps,
        wall_s=rec.wall_s, field_s=field_s, bar_updates_per_s=lat.n_bars * rec.steps / max(rec.wall_s, 1e-9),
        strain_measure="rotation delta/(S/2)" if rig.test == "bending" else "nominal strain",
        **{k: m[k] for k in ("sigma_u_MPa", "eps_u", "eps_c", "EK_peak", "ES_peak", "UD_peak", "W_peak", "G_f",
                             "W_ext_peak", "W_damp_peak", "load_peak_N", "balance_error")},
        stop_reason=rec.stop_reason, strain_rate=rig.strain_rate, t_ramp=rig.t_ramp,
        damping=settings.damping, dt_safety=settings.dt_safety, boundary_area=spec.boundary_area,
        mass_rule=spec.mass_rule, field_method=spec.field_method, post_peak_factor=settings.post_peak_factor,
        top_x=spec.top_x if rig.test == "tension" else None,
        precision="f64" if ti.lang.impl.get_runtime().default_fp == ti.f64 else "f32",
        arch=rt.arch if rt else None, threads=rt.threads if rt else None,
        units="SI; stresses MPa; energies N m/m^2 per cross-section b t at the peak",
    )
    curve = {k: rec.samples[k] for k in ("t", "nominal", "stress", "load", "EK", "ES", "UD", "W_ext", "W_damp")}
    curve["disp"] = rec.samples["nominal"] * rig.gauge  # the driven displacement delta [m]
    out = dict(summary=summary, curve=curve)
    if keep_state:
        out.update(X=lat.X, bars=lat.bars, dissipated=rec.dissipated)
    return out


def curve_csv(curve: dict, max_rows: int = 4000) -> str:
    n = len(curve["t"])
    idx = np.unique(np.linspace(0, n - 1, min(n, max_rows)).round().astype(int))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["t_s", "nominal", "stress_MPa", "load_N", "disp_m", "EK_J", "ES_J", "UD_J", "W_ext_J", "W_damp_J"])
    for i in idx:
        w.writerow([f"{curve['t'][i]:.9g}", f"{curve['nominal'][i]:.9g}", f"{curve['stress'][i] / 1e6:.9g}"]
                   + [f"{curve[k][i]:.9g}" for k in ("load", "disp", "EK", "ES", "UD", "W_ext", "W_damp")])
    return buf.getvalue()


def _curve_axis(test: str):
    if test == "bending":
        return "rotation delta/(S/2) [urad]", "flexural stress 3FS/(2tb^2) [MPa]"
    return "strain [um/m]", "stress [MPa]"


def write_single(out_dir: str, result: dict) -> None:
    s, curve = result["summary"], result["curve"]
    atomic.write_text(os.path.join(out_dir, "curve.csv"), curve_csv(curve))
    xl, yl = _curve_axis(s["test"])
    ldem_plots.curves_png(os.path.join(out_dir, "curve.png"),
                          [(f"{s['test']} {s['size']}", curve["nominal"] * 1e6, curve["stress"] / 1e6, 0)],
                          xlabel=xl, ylabel=yl, title=f"{s['test']} {s['size']} seed {s['seed']}")
    ldem_plots.damage_png(os.path.join(out_dir, "damage.png"), result["X"], result["bars"], result["dissipated"])
    atomic.write_json(os.path.join(out_dir, "summary.json"), _clean(s))


def _clean(obj):
    """JSON-safe: NaN -> None, numpy scalars -> Python."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return None if not math.isfinite(float(obj)) else float(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


# --- sweeps --------------------------------------------------------------------------------------

def _worker_init(arch: str, threads: int, precision: str) -> None:
    from fissure.app.runtime import init_taichi

    init_taichi(arch, threads, precision)


def _worker_run(spec: SpecimenSpec) -> dict:
    return run_one(spec)


def sweep_specs(base: SpecimenSpec, sizes, fields: int) -> list[SpecimenSpec]:
    """Field k of every size uses seed base.seed + k: the seeds are recorded with each run."""
    return [replace(base, size=str(size), seed=base.seed + k) for size in sizes for k in range(fields)]


def _ray_run(spec: SpecimenSpec, runtime: tuple) -> dict:
    _worker_init(*runtime)
    return run_one(spec)


def run_sweep(specs, workers: int, runtime: tuple, progress=None, ray: str | None = None) -> list[dict]:
    """Run every spec; in `workers` processes when > 1 (threads per worker = cores / workers), or
    as Ray tasks of that many threads each (`ray`: app.ray_tasks). Results come back in spec order
    whatever the completion order."""
    results = [None] * len(specs)
    order = sorted(range(len(specs)), key=lambda i: -_cost(specs[i]))  # big ones first: better packing
    if ray is not None:
        from fissure.app import ray_tasks

        threads = runtime[1] or 1
        with ray_tasks.connected(ray, workers * threads) as connection:
            calls = [(specs[i], runtime) for i in order]
            for done, (k, result) in enumerate(ray_tasks.completed(connection, _ray_run, calls, threads), 1):
                results[order[k]] = result
                if progress:
                    progress(done, result["summary"])
        return results
    if workers <= 1:
        for done, i in enumerate(order, 1):
            results[i] = run_one(specs[i])
            if progress:
                progress(done, results[i]["summary"])
        return results
    arch, threads, precision = runtime
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"), initializer=_worker_init,
                             initargs=(arch, threads, precision)) as pool:
        futures = {pool.submit(_worker_run, specs[i]): i for i in order}
        for done, fut in enumerate(as_completed(futures), 1):
            i = futures[fut]
            results[i] = fut.result()
            if progress:
                progress(done, results[i]["summary"])
    return results


def _cost(spec: SpecimenSpec) -> float:
    if spec.test == "bending":
        return {"small": 1, "medium": 8, "large": 64}.get(spec.size, 1)
    return float(spec.size) ** (3 if spec.test == "compression" else 2)


def summarise(results: list[dict], test: str) -> dict:
    """Per-size mean and sd of each figure, the exponents from the means, and for the tension
    sweep at Lc = 1.5 mm the comparison with Kosteski et al. 2024 Table 5."""
    from fissure.sim.ldem.analysis import exponents, size_stats

    by_size: dict = {}
    for r in results:
        by_size.setdefault(r["summary"]["size"], []).append(r["summary"])
    sizes = sorted(by_size, key=lambda s: by_size[s][0]["size_mm"])
    table = []
    for s in sizes:
        runs = by_size[s]
        row = dict(size=s, size_mm=runs[0]["size_mm"], fields=len(runs), seeds=[r["seed"] for r in runs],
                   wall_s=sum(r["wall_s"] for r in runs), **size_stats(runs, TABLE_KEYS))
        table.append(row)
    b = [row["size_mm"] for row in table]
    mean = lambda key: [row[key]["mean"] for row in table]
    exps = exponents(b, mean("sigma_u_MPa"), mean("eps_u"), mean("G_f"), test)
    out = dict(sizes=table, exponents=exps, **exps)
    lc = {r["summary"]["lc_mm"] for r in results}
    if test == "tension" and lc == {1.5}:
        out["paper_table5"] = _paper_comparison(table)
    return out


def _paper_comparison(table) -> list[dict]:
    rows = []
    for row in table:
        paper = PAPER_TABLE5.get(int(round(row["size_mm"])))
        if paper is None:
            continue
        scale = dict(sigma_u_MPa=1.0, eps_u=1e6, eps_c=1e6, EK_peak=1.0, ES_peak=1.0, UD_peak=1.0)
        cmp = {}
        for key, ref in zip(PAPER_KEYS, paper):
            ours = row[key]["mean"] * scale[key]
            cmp[key] = dict(paper=ref, ours=ours, ratio=ours / ref if ref else math.nan)
        rows.append(dict(size_mm=row["size_mm"], **cmp))
    return rows


def sweep_table_text(summary: dict, test: str) -> str:
    kin = "phi_u" if test == "bending" else "eps_u"
    kc = "phi_c" if test == "bending" else "eps_c"
    unit = " urad" if test == "bending" else " um/m"
    lines = [f"{'b':>7} {'n':>2} {'sigma_u MPa':>15} {kin + unit:>13} {kc + unit:>14} {'E_K':>11} "
             f"{'E_S':>11} {'U_D':>11} {'G_f':>9}"]
    for row in summary["sizes"]:
        f = lambda k, s=1.0, p=2: f"{row[k]['mean'] * s:.{p}f}+-{row[k]['sd'] * s:.{p}f}"
        lines.append(f"{row['size']:>7} {row['fields']:>2} {f('sigma_u_MPa'):>15} {f('eps_u', 1e6, 0):>13} "
                     f"{f('eps_c', 1e6, 0):>14} {f('EK_peak', 1, 2):>11} {f('ES_peak', 1, 0):>11} "
                     f"{f('UD_peak', 1, 0):>11} {row['G_f']['mean']:>9.1f}")
    e = summary["exponents"]
    kd = "d_chi" if test == "bending" else "d_eps"
    lines.append(f"d_sigma = {e['d_sigma']:.4f}  {kd} = {e[kd]:.4f}  d_G = {e['d_G']:.4f}  sum = {e['d_sum']:.4f}")
    lines.append(f"sigma_u* = {e['sigma_u_star']:.4g} MPa mm^d_sigma  eps_u* = {e['eps_u_star'] * 1e6:.4g} um/m mm^d  "
                 f"G_f* = {e['G_f_star']:.4g} N m/m^2 mm^-d_G   (b in mm)")
    if "paper_table5" in summary:
        lines.append("Kosteski et al. 2024 Table 5 (paper / ours / ratio):")
        for row in summary["paper_table5"]:
            parts = [f"{k.split('_')[0]} {row[k]['paper']:g}/{row[k]['ours']:.3g}/{row[k]['ratio']:.2f}" for k in PAPER_KEYS]
            lines.append(f"  b={row['size_mm']:g}: " + "  ".join(parts))
    return "\n".join(lines)


def write_sweep(out_dir: str, config: dict, results: list[dict], summary: dict, wall_s: float) -> None:
    test = config["test"]
    runs = [r["summary"] for r in results]
    for r in results:
        s = r["summary"]
        atomic.write_text(os.path.join(out_dir, "curves", f"{test}_{s['size']}_seed{s['seed']}.csv"), curve_csv(r["curve"], 1500))
    buf = io.StringIO()
    keys = ["size", "size_mm", "seed", "lc_mm", "sigma_u_MPa", "eps_u", "eps_c", "EK_peak", "ES_peak", "UD_peak",
            "G_f", "W_peak", "balance_error", "dt", "steps", "wall_s", "bars", "stop_reason"]
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(keys)
    for s in runs:
        w.writerow([s[k] for k in keys])
    atomic.write_text(os.path.join(out_dir, "runs.csv"), buf.getvalue())
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["size", "size_mm", "fields"] + [f"{k}_{m}" for k in TABLE_KEYS for m in ("mean", "sd")])
    for row in summary["sizes"]:
        w.writerow([row["size"], row["size_mm"], row["fields"]] + [row[k][m] for k in TABLE_KEYS for m in ("mean", "sd")])
    atomic.write_text(os.path.join(out_dir, "table.csv"), buf.getvalue())
    xl, yl = _curve_axis(test)
    sizes = [row["size"] for row in summary["sizes"]]
    ldem_plots.curves_png(os.path.join(out_dir, "curves.png"),
                          [(f"b={r['summary']['size']}", r["curve"]["nominal"] * 1e6, r["curve"]["stress"] / 1e6,
                            sizes.index(r["summary"]["size"])) for r in results], xlabel=xl, ylabel=yl,
                          title=f"{test}, Lc = {config['lc_mm']:g} mm")
    e = summary["exponents"]
    kin = "d_chi" if test == "bending" else "d_eps"
    col = lambda k, s=1.0: ([row[k]["mean"] * s for row in summary["sizes"]], [row[k]["sd"] * s for row in summary["sizes"]])
    ldem_plots.fits_png(os.path.join(out_dir, "fits.png"), [row["size_mm"] for row in summary["sizes"]], [
        (f"sigma_u  d_sigma = {e['d_sigma']:.3f}", "MPa", *col("sigma_u_MPa"), -e["d_sigma"], e["sigma_u_star"]),
        (f"{'phi_u' if test == 'bending' else 'eps_u'}  {kin} = {e[kin]:.3f}", "um/m", *col("eps_u", 1e6), -e[kin],
         e["eps_u_star"] * 1e6),
        (f"G_f  d_G = {e['d_G']:.3f}", "N m/m^2", *col("G_f"), e["d_G"], e["G_f_star"]),
    ])
    doc = dict(config=config, wall_s=wall_s, **summary, runs=runs)
    atomic.write_json(os.path.join(out_dir, "sweep.json"), _clean(doc))

