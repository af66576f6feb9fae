"""Markdown tables for docs/ldem.md from the sweep.json files the LDEM runs wrote.

    python assets/ldem/tables.py sensitivity [out/ldem/sensitivity]
    python assets/ldem/tables.py table5 out/ldem/tension_lc1.5
    python assets/ldem/tables.py sizes DIR            # any sweep: per-size mean +- sd
    python assets/ldem/tables.py exponents DIR...     # one row of exponents per sweep
    python assets/ldem/tables.py gates out/ldem/tension_lc1.5   # the issue's acceptance gates
"""
import json
import math
import sys
from pathlib import Path

ROWS = [  # sensitivity rows: folder, what changed
    ("baseline", "defaults: full face areas, D_f = 1000/s, dt = 0.9 dt_crit, independent bars, paper masses, 0.1/s, f32"),
    ("area_continuum", "face bars halved, edge bars quartered"),
    ("damping_0", "D_f = 0"),
    ("damping_250", "D_f = 250/s"),
    ("damping_4000", "D_f = 4000/s"),
    ("damping_16000", "D_f = 16000/s"),
    ("dt_0.45", "dt = 0.45 dt_crit"),
    ("field_fft", "G_f field by FFT at Lc = 1.5 mm (neighbours weakly correlated)"),
    ("field_spectral", "G_f field by spectral sums at Lc = 1.5 mm"),
    ("mass_volume", "masses rho L^3 / 2 per centre, / 16 per corner share"),
    ("mass_bars", "bar halves only, no mass-deficit correction"),
    ("rate_0.05", "strain rate 0.05/s"),
    ("precision_f64", "f64 arithmetic"),
    ("top_x_held", "pulled face clamped in x too (like the fixed face)"),
]


def load(path) -> dict:
    return json.loads((Path(path) / "sweep.json").read_text())


def fmt(row, key, scale=1.0, digits=2):
    m, s = row[key]["mean"], row[key]["sd"]
    if m is None:
        return "-"
    return f"{m * scale:.{digits}f} ± {(s or 0) * scale:.{digits}f}"


def by_size(doc):
    return {int(round(r["size_mm"])): r for r in doc["sizes"]}


def sensitivity(root="out/ldem/sensitivity"):
    base = by_size(load(Path(root) / "baseline"))
    print("| choice | b | σ_u [MPa] | ε_u [µm/m] | ε_c [µm/m] | Δσ_u | Δε_u | Δε_c |")
    print("|---|---|---|---|---|---|---|---|")
    for name, what in ROWS:
        folder = Path(root) / name
        if not (folder / "sweep.json").exists():
            print(f"| {what} | - | not run | | | | | |")
            continue
        rows = by_size(load(folder))
        for b in sorted(rows):
            r, r0 = rows[b], base[b]
            rel = lambda k: 100 * (r[k]["mean"] / r0[k]["mean"] - 1) if r0[k]["mean"] else math.nan
            print(f"| {what if b == min(rows) else ''} | {b} | {fmt(r, 'sigma_u_MPa')} | {fmt(r, 'eps_u', 1e6, 0)} | "
                  f"{fmt(r, 'eps_c', 1e6, 0)} | {rel('sigma_u_MPa'):+.1f}% | {rel('eps_u'):+.1f}% | {rel('eps_c'):+.1f}% |")


def table5(path):
    doc = load(path)
    print("| b [mm] | σ_u paper / ours / ratio | ε_u [µm/m] | ε_c [µm/m] | E_K [N m/m²] | E_S | U_D |")
    print("|---|---|---|---|---|---|---|")
    for row in doc.get("paper_table5", []):
        cells = []
        for key in ("sigma_u_MPa", "eps_u", "eps_c", "EK_peak", "ES_peak", "UD_peak"):
            c = row[key]
            cells.append(f"{c['paper']:g} / {c['ours']:.3g} / {c['ratio']:.2f}")
        print(f"| {row['size_mm']:g} | " + " | ".join(cells) + " |")


def sizes(path):
    doc = load(path)
    bend = doc["config"]["test"] == "bending"
    k, unit = ("φ", "µrad") if bend else ("ε", "µm/m")
    print(f"| b | fields | σ_u [MPa] | {k}_u [{unit}] | {k}_c [{unit}] | E_K | E_S | U_D | G_f [N m/m²] | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in doc["sizes"]:
        print(f"| {r['size']} | {r['fields']} | {fmt(r, 'sigma_u_MPa')} | {fmt(r, 'eps_u', 1e6, 0)} | "
              f"{fmt(r, 'eps_c', 1e6, 0)} | {fmt(r, 'EK_peak', 1, 2)} | {fmt(r, 'ES_peak', 1, 0)} | "
              f"{fmt(r, 'UD_peak', 1, 0)} | {fmt(r, 'G_f', 1, 0)} | {r['wall_s']:.0f} |")


def exponents(*paths):
    print("| sweep | d_σ | d_ε (d_χ) | d_G | sum | σ_u* | ε_u* [µm/m] | G_f* | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for p in paths:
        doc = load(p)
        c = doc["config"]
        kin = doc.get("d_eps", doc.get("d_chi"))
        label = f"{c['test']} Lc={c['lc_mm']:g}" + (f" {c['platens']}" if c.get("platens") else "")
        print(f"| {label} | {doc['d_sigma']:.4f} | {kin:.4f} | {doc['d_G']:.4f} | {doc['d_sum']:.4f} | "
              f"{doc['sigma_u_star']:.4g} | {doc['eps_u_star'] * 1e6:.4g} | {doc['G_f_star']:.4g} | {doc['wall_s']:.0f} |")


def _median_by_size(doc, key):
    out = {}
    for r in doc["runs"]:
        if r[key] is not None:
            out.setdefault(int(round(r["size_mm"])), []).append(r[key])
    return {b: sorted(v)[len(v) // 2] if len(v) % 2 else 0.5 * sum(sorted(v)[len(v) // 2 - 1:len(v) // 2 + 1])
            for b, v in out.items()}


def gates(path):
    doc = load(path)
    rows = by_size(doc)
    ds, dsum, dg = doc["d_sigma"], doc["d_sum"], doc["d_G"]
    print(f"| gate | value | pass |\n|---|---|---|")
    print(f"| abs(d_sigma) <= 0.05 | {ds:.4f} | {'yes' if abs(ds) <= 0.05 else 'NO'} |")
    print(f"| d_sigma + d_eps + d_G = 1.00 +- 0.10 | {dsum:.4f} | {'yes' if abs(dsum - 1) <= 0.1 else 'NO'} |")
    print(f"| d_G >= 0.8 | {dg:.4f} | {'yes' if dg >= 0.8 else 'NO'} |")
    means = [rows[b]["eps_c"]["mean"] for b in sorted(rows)]
    med = _median_by_size(doc, "eps_c")
    meds = [med[b] for b in sorted(rows)]
    import numpy as np

    lb = np.log(sorted(rows))
    slope_mean = np.polyfit(lb, np.log(means), 1)[0]
    slope_med = np.polyfit(lb, np.log(meds), 1)[0]
    mono = lambda v: all(a > b for a, b in zip(v, v[1:]))
    print(f"| eps_c falls with size | log-log slope {slope_mean:+.3f} (means), {slope_med:+.3f} (medians); "
          f"means monotone: {'yes' if mono(means) else 'no'}, medians monotone: {'yes' if mono(meds) else 'no'} | "
          f"{'yes' if slope_mean < 0 and slope_med < 0 else 'NO'} (trend) |")
    worst = max(abs(rows[b]["sigma_u_MPa"]["mean"] / 13.46 - 1) for b in rows)
    bad = [f"{b}: {rows[b]['sigma_u_MPa']['mean'] / 13.46:.3f}" for b in sorted(rows)
           if abs(rows[b]["sigma_u_MPa"]["mean"] / 13.46 - 1) > 0.15]
    print(f"| mean sigma_u within 15% of 13.46 MPa at every size | worst {100 * worst:.1f}% "
          f"{'(' + ', '.join(bad) + ')' if bad else ''} | {'yes' if not bad else 'NO'} |")
    print("\nmedian eps_c [um/m] by size: " + ", ".join(f"{b}: {1e6 * med[b]:.0f}" for b in sorted(med)))


if __name__ == "__main__":
    cmd, *rest = sys.argv[1:] or ["sensitivity"]
    {"sensitivity": sensitivity, "table5": table5, "sizes": sizes, "exponents": exponents, "gates": gates}[cmd](*rest)
