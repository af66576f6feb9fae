"""Mesh objectivity of the slab's tear: the slab of assets/scenes/slab.toml at four cell sizes
(quick, two between, full), run for --frames frames; prints one JSON line with, per cell size,
the tet count, the step and time of complete separation (the first step after which the largest
piece holds less than 95 % of the tets), the main crack's position (mean rest x of the faces
between the two largest pieces), the fragment count, one-tet fragments, crumbs (pieces of at
most sim.fracture.topology.CRUMB_TETS tets), the crack area at rest, and the wall time.

    python tests/benchmarks/study_objectivity.py [--frames 8] [--cells 0.0625 0.045 0.0325 0.0215] [--rounds N]
        [--nonlocal-length L] [--no-contact]

--rounds sets [fracture] redistribution_rounds, --nonlocal-length [fracture] nonlocal_length (m),
--no-contact turns [contact] pieces off (default: the scene's).
"""
import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
import fissure.app  # noqa: E402,F401  (before numpy: one BLAS thread)


def run(cell: float, frames: int, rounds: int | None = None, nonlocal_length: float | None = None,
        contact: bool = True) -> dict:
    import numpy as np

    from fissure.app.build.inputs import build_inputs, build_world
    from fissure.app.scene.load import load_scene
    from fissure.sim.fracture.topology import CRUMB_TETS

    spec = load_scene("slab").with_overrides(preset="")
    spec = dataclasses.replace(spec, objects=(dataclasses.replace(spec.objects[0], cell_size=cell),))
    if rounds is not None:
        spec = dataclasses.replace(spec, fracture=dataclasses.replace(spec.fracture, redistribution_rounds=rounds))
    if nonlocal_length is not None:
        spec = dataclasses.replace(spec, fracture=dataclasses.replace(spec.fracture, nonlocal_length=nonlocal_length))
    if not contact:
        spec = dataclasses.replace(spec, contact=dataclasses.replace(spec.contact, pieces=False))
    inputs = build_inputs(spec)
    started = time.perf_counter()
    w = build_world(spec, inputs)
    try:
        for _ in range(frames * spec.substeps_per_frame):
            w.step()
        state = w.frame_state()
        g = w.graph
        sizes = np.bincount(state.tet_fragment)
        a, b = np.argsort(sizes)[::-1][:2]
        ft = g.face_tets
        between = w.face_separated & (((state.tet_fragment[ft[:, 0]] == a) & (state.tet_fragment[np.maximum(ft[:, 1], 0)] == b))
                                      | ((state.tet_fragment[ft[:, 0]] == b) & (state.tet_fragment[np.maximum(ft[:, 1], 0)] == a)))
        X = inputs.mesh.X
        tri = X[g.faces]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        crack_x = float(np.average(tri[between].mean(axis=1)[:, 0], weights=area[between])) if between.any() else None
        step, t = w.separated_at if w.separated_at else (None, None)
        return {"cell_size": cell, "tets": int(inputs.mesh.n_tets), "separated_step": step,
                "separated_time": None if t is None else round(t, 6), "crack_x": None if crack_x is None else round(crack_x, 4),
                "fragments": int(len(sizes)), "one_tet": int((sizes == 1).sum()), "crumbs": int((sizes <= CRUMB_TETS).sum()),
                "crack_area_m2": round(float(area[w.face_separated].sum()), 4),
                "unconverged_steps": int(w.solver.unconverged_steps),
                "redistribution_solves": int(w.redistribution_solves), "smoothing_passes": w.fracture.smoothing_passes, "wall_s": round(time.perf_counter() - started, 1)}
    finally:
        w.close()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--cells", type=float, nargs="+", default=[0.0625, 0.045, 0.0325, 0.0215])
    parser.add_argument("--rounds", type=int, default=None, help="[fracture] redistribution_rounds (default: the scene's)")
    parser.add_argument("--nonlocal-length", type=float, default=None, help="[fracture] nonlocal_length, m (default: the scene's)")
    parser.add_argument("--no-contact", action="store_true", help="[contact] pieces = false")
    args = parser.parse_args()
    from fissure.app.runtime import init_taichi

    init_taichi("cpu", None, "f32")
    rows = []
    for cell in args.cells:
        rows.append(run(cell, args.frames, args.rounds, args.nonlocal_length, not args.no_contact))
        print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    print(json.dumps({"frames": args.frames, "rounds": args.rounds, "nonlocal_length": args.nonlocal_length,
                      "contact": not args.no_contact, "runs": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
