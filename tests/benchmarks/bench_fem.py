"""FEM solver benchmark on the slab scene: prints one JSON line.

    python tests/benchmarks/bench_fem.py --tets 84000 [--frames 2] [--baseline-frames 2] [--no-fracture]
                                         [--material isotropic|anisotropic|plastic] [--contact]

The slab of assets/scenes/slab.toml (material, hinge, grip, ground, dt, solver and fracture
settings as in the file) meshed at the cell size whose tet count is closest to --tets. --material
anisotropic adds the fibre term (fibre_stiffness 10, fibres along the slab's length; the strength
stays isotropic, so the slab tears as the isotropic one does and the timings compare the same
work), plastic a yield stress of half the strength (von Mises flow after every step). Fields:

  tets, nodes, cell_size
  ms_per_cg_iter       one PCG iteration (warm; best of 15 batches of 20: the machine is shared
                       and noisy) on the first Newton system after one step
  cg_iters_per_newton, newton_per_step
                       over the timed frames (fracture as in the scene unless --no-fracture)
  s_per_frame          simulation wall time per frame (substeps_per_frame implicit steps, fracture,
                       node splitting; no export or rendering), kernels already compiled
  first_step_s         the first step of the process: kernel compile (or cache load) plus one step
  coarse_dim, aggregates
  block_jacobi         the same numbers with the plain block-Jacobi preconditioner, over
                       --baseline-frames frames from the rest state (0 skips it)
  contact              with --contact: the same frames with contact between pieces on ([contact]
                       pieces = true; the slab is one piece until it tears, so over the first
                       frames nothing touches), its s_per_frame, cg and Newton counts, pairs at the
                       end, and contact_cost = its s_per_frame / the run's without contact
  fracture, material   whether fracture was on; the material variant
  load_avg             1-minute load average before and after (the machine may be shared)
"""
import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
import fissure.app  # noqa: E402,F401  (before numpy: one BLAS thread)


def slab_spec(target_tets: int):
    """The slab scene with its object's cell size set to give about target_tets tets."""
    from fissure.app.scene.load import load_scene
    from fissure.sim.model.mesh import box_bcc

    spec = load_scene("slab").with_overrides(preset="")
    obj = spec.objects[0]

    def count(cell):
        return box_bcc(obj.size, obj.center, cell, obj.jitter, seed=spec.seed).n_tets

    guess = obj.cell_size * (count(obj.cell_size) / target_tets) ** (1.0 / 3.0)
    cell = min((guess * (1.0 + 0.005 * k) for k in range(-8, 9)), key=lambda c: abs(count(c) - target_tets))
    return dataclasses.replace(spec, objects=(dataclasses.replace(obj, cell_size=cell),) + spec.objects[1:]), cell


MATERIALS = ("isotropic", "anisotropic", "plastic")
CG_BATCHES, CG_BATCH = 15, 20


def with_material(inputs, variant: str) -> None:
    """The slab's materials (the slab and its tab) as in the scene, with fibres along x, or
    plastic (module docstring)."""
    import numpy as np

    if variant == "anisotropic":
        inputs.materials = [dataclasses.replace(m, fibre_stiffness=10.0) for m in inputs.materials]
        inputs.mesh.tet_fibre = np.tile([1.0, 0.0, 0.0], (inputs.mesh.n_tets, 1))
    elif variant == "plastic":
        inputs.materials = [dataclasses.replace(m, yield_stress=0.5 * m.strength) for m in inputs.materials]


def ms_per_cg_iteration(world) -> float:
    """Warm PCG iterations on the current state's first Newton system (all kept active)."""
    s = world.solver
    n, m = world.n_nodes, world.body.n_tets
    s.prepare_solve(refresh=True)
    n_agg = s.pre.layout.n_aggregates
    pcg = s.pcg
    best = float("inf")
    for _ in range(CG_BATCHES):
        start = time.perf_counter()
        for _ in range(CG_BATCH):
            pcg.keep_iterating()
            pcg.iteration(n, m, n_agg, 0)
        _ = pcg.rz[None]  # wait for the device
        best = min(best, (time.perf_counter() - start) / CG_BATCH)
    return 1e3 * best


def run(spec, inputs, preconditioner: str, frames: int, pieces: bool = False) -> dict:
    from fissure.sim.terms.registry import PieceContactSettings
    from fissure.sim.world import World

    settings = dataclasses.replace(inputs.solver, preconditioner=preconditioner)
    terms = {**inputs.terms, "pieces": dataclasses.replace(inputs.terms.get("pieces", PieceContactSettings()), pieces=pieces)}
    world = World(inputs.mesh, inputs.materials, inputs.constraints, settings, inputs.fracture, seed=spec.seed,
                  initial_velocity=inputs.initial_velocity, terms=terms)
    start = time.perf_counter()
    world.step()
    first = time.perf_counter() - start
    ms_iter = ms_per_cg_iteration(world)
    s = world.solver
    newton0, cg0 = s.total_newton_iters, s.total_cg_iters
    steps = frames * spec.substeps_per_frame
    start = time.perf_counter()
    for _ in range(steps):
        world.step()
    wall = time.perf_counter() - start
    newton, cg = s.total_newton_iters - newton0, s.total_cg_iters - cg0
    out = {
        "ms_per_cg_iter": round(ms_iter, 3),
        "cg_iters_per_newton": round(cg / max(newton, 1), 2),
        "newton_per_step": round(newton / max(steps, 1), 3),
        "s_per_frame": round(wall / max(frames, 1), 3),
        "frames": frames,
        "first_step_s": round(first, 2),
        "broken_edges": world.broken_edges,
        "nodes_final": world.n_nodes,
    }
    if preconditioner == "two_level":
        out.update(coarse_dim=s.pre.layout.coarse_dim, aggregates=s.pre.layout.n_aggregates,
                   coarse_refreshes=s.coarse_refreshes)
    if pieces:
        out.update(pairs=int(s.pieces.count[None]), unconverged_steps=s.unconverged_steps)
    world.close()
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tets", type=int, default=84_000)
    parser.add_argument("--frames", type=int, default=2, help="timed frames with the two-level preconditioner")
    parser.add_argument("--baseline-frames", type=int, default=2, help="timed frames with block Jacobi (0: skip)")
    parser.add_argument("--arch", default="cpu")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--precision", default="f32")
    parser.add_argument("--no-fracture", action="store_true", help="elastic only (no breaks, no splitting)")
    parser.add_argument("--material", choices=MATERIALS, default="isotropic",
                        help="the slab's material: as in the scene, with fibres, or plastic")
    parser.add_argument("--contact", action="store_true",
                        help="also time the same frames with contact between pieces on (contact_cost)")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()[0]

    from fissure.app.runtime import init_taichi

    runtime = init_taichi(args.arch, args.threads, args.precision)
    from fissure.app.build.inputs import build_inputs

    spec, cell = slab_spec(args.tets)
    inputs = build_inputs(spec)
    if args.no_fracture:
        inputs.fracture = dataclasses.replace(inputs.fracture, enabled=False)
    with_material(inputs, args.material)
    result = {"tets": inputs.mesh.n_tets, "nodes": inputs.mesh.n_vertices, "cell_size": round(cell, 5),
              "arch": runtime.arch, "precision": args.precision, "threads": args.threads,
              "substeps_per_frame": spec.substeps_per_frame, "fracture": inputs.fracture.enabled,
              "material": args.material}
    result.update(run(spec, inputs, "two_level", args.frames))
    if args.contact:
        result["contact"] = run(spec, inputs, "two_level", args.frames, pieces=True)
        result["contact_cost"] = round(result["contact"]["s_per_frame"] / max(result["s_per_frame"], 1e-9), 3)
    if args.baseline_frames > 0:
        result["block_jacobi"] = run(spec, inputs, "block_jacobi", args.baseline_frames)
    result["load_avg"] = [round(load_before, 2), round(os.getloadavg()[0], 2)]
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
