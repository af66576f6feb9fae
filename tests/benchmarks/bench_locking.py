"""How much too stiff linear tets make a bending beam, by cells through its thickness: a cantilever
(1.0 x 0.1 x 0.1 m, clamped at x = 0, E 1 GPa, nu 0.3) sagging under its own weight, settled with
mass damping, its tip's deflection against Timoshenko's beam (w L^4 / (8 E I) + w L^2 / (2 k G A),
k = 10 (1 + nu) / (12 + 11 nu)) and against the mesh-converged deflection (extrapolated from the
two finest meshes as d = d_inf (1 - c / n^2)). Prints one JSON object.

    python tests/benchmarks/bench_locking.py [--cells 2 3 4 5 6] [--nu 0.3]"""
import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

LENGTH, DEPTH = 1.0, 0.1
E, DENSITY, G = 1e9, 1e3, 9.81


def timoshenko(nu: float) -> float:
    area, inertia = DEPTH * DEPTH, DEPTH ** 4 / 12
    shear, k = E / (2 * (1 + nu)), 10 * (1 + nu) / (12 + 11 * nu)
    w = DENSITY * G * area
    return w * LENGTH ** 4 / (8 * E * inertia) + w * LENGTH ** 2 / (2 * k * shear * area)


def sag(cells: int, nu: float) -> dict:
    """The settled tip deflection (m) of the beam meshed with `cells` cells through its depth."""
    from fissure.sim.model.constraints import Constraint
    from fissure.sim.model.material import Material
    from fissure.sim.model.mesh import box_bcc
    from fissure.sim.model.thickness import thinnest_part
    from fissure.sim.solver import SolverSettings
    from fissure.sim.terms.registry import DampingSettings, GroundSettings
    from fissure.sim.world import FractureSettings, World

    cell = DEPTH / cells
    mesh = box_bcc((LENGTH, DEPTH, DEPTH), (LENGTH / 2, 0.0, 0.0), cell, 0.15, seed=0)
    settings = SolverSettings(dt=0.02, gravity=(0.0, -G, 0.0), cg_tol=1e-10, newton_tol=1e-9, cg_max_iters=5000,
                              newton_max_iters=30)
    world = World(mesh, [Material(E=E, nu=nu, density=DENSITY, strength=1e12)],
                  [Constraint("fixed", (-1.0, -1.0, -1.0), (1e-6, 1.0, 1.0))], settings,
                  FractureSettings(enabled=False),
                  terms={"ground": GroundSettings(enabled=False), "mass_damping": DampingSettings(mass=60.0)})
    tip = np.abs(mesh.X[:, 0] - LENGTH) < 1e-6
    start, before, steps = time.perf_counter(), 0.0, 0
    try:
        for steps in range(1, 201):
            world.step()
            y = world.body.nodes_numpy(("x",))["x"][tip, 1]
            deflection = float(-(y - mesh.X[tip, 1]).mean())
            if steps > 10 and abs(deflection - before) < 1e-6 * deflection:
                break
            before = deflection
    finally:
        world.close()
    return {"cells": cells, "tets": mesh.n_tets, "cells_measured": round(thinnest_part(mesh.X, mesh.T, cell).cells, 3),
            "deflection_m": deflection, "steps": steps, "seconds": round(time.perf_counter() - start, 2)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, nargs="+", default=[2, 3, 4, 5, 6])
    parser.add_argument("--nu", type=float, default=0.3)
    args = parser.parse_args()
    from fissure.app.runtime import init_taichi

    init_taichi(arch="cpu", precision="f64")
    rows = [sag(n, args.nu) for n in sorted(args.cells)]
    beam = timoshenko(args.nu)
    (n1, d1), (n2, d2) = [(r["cells"], r["deflection_m"]) for r in rows[-2:]]
    c = (d2 - d1) / (d2 / n1 ** 2 - d1 / n2 ** 2)  # d = d_inf (1 - c / n^2) through the two finest
    converged = d2 / (1 - c / n2 ** 2)
    for r in rows:
        r["of_timoshenko"] = round(r["deflection_m"] / beam, 4)
        r["too_stiff_pct"] = round(100 * (converged / r["deflection_m"] - 1), 1)
    print(json.dumps({"nu": args.nu, "timoshenko_m": beam, "converged_m": converged,
                      "converged_of_timoshenko": round(converged / beam, 4), "rows": rows}))


if __name__ == "__main__":
    main()
