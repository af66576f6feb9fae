"""LDEM throughput on the Kosteski et al. 2024 150 x 150 x 1 tension plate (b = 750 mm): bar updates per second
of the explicit step (bar forces + node gather + central differences), after a warm-up that
compiles the kernels. Prints one JSON line.

    python tests/benchmarks/bench_ldem.py [--steps 800] [--precision f32] [--threads N]
"""
import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=800)
    ap.add_argument("--modules", type=int, default=150, help="plate side in modules (150 -> b = 750 mm)")
    ap.add_argument("--precision", choices=("f32", "f64"), default="f32")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--arch", default="cpu")
    args = ap.parse_args()

    from fissure.app.runtime import init_taichi

    rt = init_taichi(args.arch, args.threads, args.precision)
    import numpy as np

    from fissure.sim.ldem.rigs import tension
    from fissure.sim.ldem.run import fracture_energy_field
    from fissure.sim.ldem.solver import LdemSolver, Loading
    from fissure.sim.ldem.stability import critical_dt

    rig = tension(args.modules * 5)
    lat = rig.lattice
    eps_p = lat.material.eps_p(fracture_energy_field(rig, 0.0015, 1))
    dt = 0.9 * critical_dt(lat)
    solver = LdemSolver(lat, eps_p, rig.constraints, Loading(dt=dt, damping=1000.0, rate=rig.rate, t_ramp=rig.t_ramp))
    solver.advance(64)  # compile and warm caches
    solver.energies()
    start = time.perf_counter()
    solver.advance(args.steps)
    solver.energies()  # forces completion of queued work
    wall = time.perf_counter() - start
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    print(json.dumps(dict(
        bars=int(lat.n_bars), nodes=int(lat.n_nodes), dof=int(lat.dof), steps=args.steps, wall_s=round(wall, 4),
        bar_updates_per_s=float(f"{lat.n_bars * args.steps / wall:.4g}"), step_ms=round(1e3 * wall / args.steps, 4),
        precision=args.precision, threads=args.threads or os.cpu_count(), arch=rt.arch, serial_path=solver.serial,
        load_avg_1min=load, kappa_max=float(np.max(solver.kappa())),
    )))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
