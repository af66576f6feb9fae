"""One quasi-static LDEM test: random G_f per bar, the explicit loop, samples of load and energies,
stopping once the load has fallen under a fraction of its peak (Kosteski et al. 2024 Sec. 5.1: 2%)."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from fissure.sim.errors import BlowUp, SimInputError
from fissure.sim.ldem.rigs import Rig, load_of
from fissure.sim.ldem.solver import LdemSolver, Loading
from fissure.sim.ldem.stability import critical_dt
from fissure.sim.model import random_field

# Mass-proportional damping D_f [1/s] (docs/ldem.md: why this value and what moves with it).
DEFAULT_DAMPING = 1000.0
DEFAULT_DT_SAFETY = 0.9  # fraction of the computed critical step


@dataclass(frozen=True)
class RunSettings:
    damping: float = DEFAULT_DAMPING
    dt_safety: float = DEFAULT_DT_SAFETY
    dt: float | None = None  # explicit step [s]; overrides dt_safety
    drop_fraction: float = 0.02  # stop when the load falls under this fraction of the peak
    samples_per_eps_p: float = 50.0  # samples per mean eps_p of nominal strain
    max_nominal: float = 0.05  # hard stop on the nominal strain
    post_peak_factor: float | None = None  # also stop at this multiple of the strain at the peak
    max_steps: int = 20_000_000
    ramp: bool = True

    def __post_init__(self):
        checks = [("damping", self.damping >= 0), ("dt_safety", 0 < self.dt_safety <= 1.0),
                  ("dt", self.dt is None or self.dt > 0), ("drop_fraction", 0 < self.drop_fraction < 1),
                  ("samples_per_eps_p", self.samples_per_eps_p > 0), ("max_nominal", self.max_nominal > 0),
                  ("post_peak_factor", self.post_peak_factor is None or self.post_peak_factor > 1),
                  ("max_steps", self.max_steps > 0)]
        for name, ok in checks:
            if not ok:
                raise SimInputError(f"run setting {name} = {getattr(self, name)}: out of range")


@dataclass
class RunRecord:
    """Samples of one run (SI units) and the final state of its bars."""

    rig: Rig
    settings: RunSettings
    dt: float
    dt_critical: float
    steps: int = 0
    wall_s: float = 0.0
    stop_reason: str = ""
    samples: dict = field(default_factory=dict)  # name -> 1-D array over samples
    kappa: np.ndarray | None = None
    damage: np.ndarray | None = None  # 1 - secant / initial stiffness
    dissipated: np.ndarray | None = None  # share of each bar's fracture energy spent
    displacement: np.ndarray | None = None


def fracture_energy_field(rig: Rig, lc: float, seed: int, method: str = "auto") -> np.ndarray:
    """G_f per bar: Weibull with the material's mean and CV (Kosteski et al. 2024 Table 2), correlated over
    lc [m] between bar midpoints; independent below the module length (Kosteski et al. 2024 Sec. 5.1)."""
    mat = rig.lattice.material
    if mat.Gf_cv == 0:
        return np.full(rig.lattice.n_bars, mat.Gf_mean)
    return random_field.weibull_field(rig.lattice.bar_midpoints(), mat.Gf_mean, cv=mat.Gf_cv, corr_length=lc,
                                      seed=seed, method=method, spacing=mat.L)


def _time_step(rig: Rig, settings: RunSettings) -> tuple[float, float]:
    crit = critical_dt(rig.lattice)
    return (settings.dt if settings.dt is not None else settings.dt_safety * crit), crit


def _check_blow_up(solver: LdemSolver, e: dict) -> None:
    """A passive lattice cannot hold more energy than the supports put in: if it does, the
    integration has gone unstable. Say where (the fastest node) and when."""
    held = e["EK"] + e["ES"]
    if held > 2.0 * max(e["W_ext"], 0.0) + 1e-12:
        v = np.linalg.norm(solver.velocity(), axis=1)
        i = int(np.argmax(v))
        x = solver.lat.X[i] * 1e3
        raise BlowUp(f"LDEM blow-up at step {solver.steps} (t = {solver.t:.6g} s): stored energy {held:.3g} J "
                     f"exceeds twice the external work {e['W_ext']:.3g} J; fastest node {i} at "
                     f"({x[0]:.1f}, {x[1]:.1f}, {x[2]:.1f}) mm, |v| = {v[i]:.3g} m/s (dt = {solver.load.dt:.3g} s)")


def run_specimen(rig: Rig, Gf: np.ndarray, settings: RunSettings | None = None, progress=None) -> RunRecord:
    """Load `rig` at its rate until the load drops under drop_fraction of its peak (or a cap).
    progress(record_so_far: dict) is called after every sample."""
    settings = settings or RunSettings()
    lat, mat = rig.lattice, rig.lattice.material
    eps_p = mat.eps_p(np.asarray(Gf, dtype=np.float64))
    dt, crit = _time_step(rig, settings)
    solver = LdemSolver(lat, eps_p, rig.constraints,
                        Loading(dt=dt, damping=settings.damping, rate=rig.rate,
                                t_ramp=rig.t_ramp if settings.ramp else 0.0))
    every = max(1, int(round(float(np.mean(eps_p)) / settings.samples_per_eps_p / (rig.strain_rate * dt))))
    onset_load = 0.05 * mat.E * float(np.mean(eps_p)) / rig.stress_per_force
    rec = RunRecord(rig=rig, settings=settings, dt=dt, dt_critical=crit)
    cols = {k: [] for k in ("t", "nominal", "load", "stress", "EK", "ES", "UD", "W_ext", "W_damp")}
    for name in rig.constraints.probes:
        cols["probe_" + name] = []
    peak, peak_nominal = -math.inf, 0.0
    start = time.perf_counter()

    def sample():
        probes = solver.probes()
        load = load_of(rig, probes)
        nominal = solver.load_parameter() / rig.gauge
        cols["t"].append(solver.t)
        cols["nominal"].append(nominal)
        cols["load"].append(load)
        cols["stress"].append(load * rig.stress_per_force)
        energies = solver.energies()
        _check_blow_up(solver, energies)
        for key, value in energies.items():
            cols[key].append(value)
        for name, value in probes.items():
            cols["probe_" + name].append(value)
        return load, nominal

    sample()
    while True:
        solver.advance(every)
        load, nominal = sample()
        if load > peak:
            peak, peak_nominal = load, nominal
        if progress is not None:
            progress(dict(nominal=nominal, stress=load * rig.stress_per_force, peak_stress=peak * rig.stress_per_force,
                          steps=solver.steps))
        if peak > onset_load and load < settings.drop_fraction * peak and nominal > peak_nominal:
            rec.stop_reason = f"load under {settings.drop_fraction:g} of peak"
            break
        if settings.post_peak_factor and peak > onset_load and nominal > settings.post_peak_factor * peak_nominal:
            rec.stop_reason = f"strain {settings.post_peak_factor:g} x strain at peak"
            break
        if nominal >= settings.max_nominal:
            rec.stop_reason = f"nominal strain cap {settings.max_nominal:g}"
            break
        if solver.steps >= settings.max_steps:
            rec.stop_reason = f"step cap {settings.max_steps}"
            break
    rec.wall_s = time.perf_counter() - start
    rec.steps = solver.steps
    rec.samples = {k: np.asarray(v, dtype=np.float64) for k, v in cols.items()}
    rec.kappa = solver.kappa()
    rec.damage = solver.damage()
    rec.dissipated = solver.dissipated_fraction()
    rec.displacement = solver.displacement()
    return rec
