"""One run: scene -> world -> per-frame fragment files -> PNG frames -> summary.json.

Frame k is the state at time k / fps (frame 0 is the rest state). Every output file is written
under a temporary name and renamed, so an interrupted run leaves only complete files, and the
summary says how far it got."""
from __future__ import annotations

import contextlib
import os
import re
import sys
import time
from pathlib import Path

from app import look
from render.atomic import write_json
from app.build import build_inputs
from app.collider_mesh import collider_frame
from app.errors import RunFailed, Terminated, UserError
from app.export import fragment_frame
from app.progress import Progress, long_run_warning

FRAME_PNG = "frames/{:04d}.png"
FRAGMENT_PLY = "fragments/{:04d}.ply"
COLLIDER_PLY = "colliders/{:04d}.ply"


def numbered(folder: Path, suffix: str) -> list[Path]:
    """The per-frame files NNNN<suffix> of a folder (four digits or more: frame 10000 too), in
    frame order."""
    files = [p for p in folder.glob(f"*{suffix}") if len(p.stem) >= 4 and p.stem.isdigit()]
    return sorted(files, key=lambda p: int(p.stem))


OUTPUT_FOLDERS = (("frames", ".png"), ("fragments", ".ply"), ("colliders", ".ply"))
# the temporary names render.atomic writes under: a run killed mid-write leaves one behind
_STALE_PART = re.compile(r"\.(\d{4,}|summary|render)\.part\d+\.(png|ply|json)")


def check_output_folder(out: Path) -> None:
    """One line (UserError) if the run could not write into `out`: a file in the way, a
    read-only folder; checked before anything is computed or written."""
    for parent in [out, *out.parents]:
        if parent.exists():
            if not parent.is_dir():
                raise UserError(f"--out {out}: {parent} is a file, expected a folder")
            if not os.access(parent, os.W_OK | os.X_OK):
                raise UserError(f"--out {out}: {parent} is not writable")
            break
    for folder, _suffix in OUTPUT_FOLDERS:
        sub = out / folder
        if sub.exists() and (not sub.is_dir() or not os.access(sub, os.W_OK | os.X_OK)):
            raise UserError(f"--out {out}: {sub} is {'not a folder' if not sub.is_dir() else 'not writable'}")


def clear_outputs(out: Path) -> None:
    """Remove frames and fragment files of an earlier run into the same folder, and the
    temporary files of a run that was killed while writing."""
    for folder, suffix in OUTPUT_FOLDERS:
        for old in numbered(out / folder, suffix):
            old.unlink()
    for folder in (out, *(out / f for f, _ in OUTPUT_FOLDERS)):
        for stale in folder.glob(".*.part*"):
            if _STALE_PART.fullmatch(stale.name):
                stale.unlink()
    (out / "summary.json").unlink(missing_ok=True)


def run_scene(spec, out: Path, runtime, quiet: bool = False) -> dict:
    from render.fragfile import write_fragments
    from render.imageio import write_png
    from render.renderer import render_frame
    from sim.errors import BlowUp
    from sim.world import World

    started = time.perf_counter()
    check_output_folder(out)
    inputs = build_inputs(spec)  # bad meshes and constraints fail here, before anything is written
    for warning in inputs.mesh.warnings:
        print(f"fissure: warning: {warning}", file=sys.stderr)
    camera, light, style, res = look.render_settings(spec)
    world = World(inputs.mesh, inputs.materials, inputs.constraints, inputs.solver, inputs.fracture,
                  seed=spec.seed, initial_velocity=inputs.initial_velocity, colliders=inputs.colliders)
    try:
        out.mkdir(parents=True, exist_ok=True)
        clear_outputs(out)
        look.save(out, camera, light, style, res)
    except OSError as err:
        raise UserError(f"--out {out}: cannot write there ({err.strerror or err})") from None
    summary = _summary_head(spec, runtime, world)
    progress = Progress(spec.frames, f"{spec.name}", quiet)
    sim_s = render_s = 0.0
    frame_seconds: list[float] = []
    warned = False
    frame = 0
    try:
        for frame in range(spec.frames):
            t0 = time.perf_counter()
            if frame > 0:
                for _ in range(spec.substeps_per_frame):
                    world.step()
            state = world.frame_state()
            t1 = time.perf_counter()
            frag = fragment_frame(state, frame)
            write_fragments(out / FRAGMENT_PLY.format(frame), frag)
            shapes = None
            if inputs.colliders:
                shapes = collider_frame(inputs.colliders, state.time, frame)
                write_fragments(out / COLLIDER_PLY.format(frame), shapes)
            write_png(out / FRAME_PNG.format(frame), render_frame(frag, camera, light, style, res, colliders=shapes))
            t2 = time.perf_counter()
            sim_s += t1 - t0
            render_s += t2 - t1
            summary["per_frame"].append({"frame": frame, "time": round(state.time, 9), "fragments": state.n_fragments,
                                         "broken_edges": state.broken_edges, "plastic_tets": state.plastic_tets, "nodes": world.n_nodes,
                                         "largest_fragments": _largest(state.tet_fragment),
                                         "collider_centers": [c.center_at(state.time).round(9).tolist()
                                                              for c in inputs.colliders],
                                         "sim_s": round(t1 - t0, 4), "render_s": round(t2 - t1, 4)})
            progress.update(frame + 1, f"fragments {state.n_fragments} broken {state.broken_edges}")
            if frame > 0:
                frame_seconds.append(t2 - t0)
                warning = None if warned else long_run_warning(frame_seconds, spec.frames - frame - 1)
                if warning:
                    print(warning, file=sys.stderr)
                    warned = True
        summary["status"] = "complete"
    except OSError as err:  # the disk filled up, a folder went read-only under the run
        summary["status"] = "failed"
        with contextlib.suppress(OSError):
            _finish(summary, world, started, sim_s, render_s, out)
        raise RunFailed(f"cannot write {err.filename or out} ({err.strerror or err}) during frame {frame}; "
                        f"frames 0..{frame - 1} are in {out}") from None
    except BlowUp as err:
        summary["status"] = "failed"
        _finish(summary, world, started, sim_s, render_s, out)
        raise RunFailed(f"{err}; frames 0..{frame - 1} are in {out}") from None
    except KeyboardInterrupt as stop:
        what = "terminated" if isinstance(stop, Terminated) else "interrupted"
        summary["status"] = what
        _finish(summary, world, started, sim_s, render_s, out)
        progress.message(f"{what} during frame {frame} (t = {world.time:.3f} s); frames 0..{frame - 1} are in {out}")
        raise
    _finish(summary, world, started, sim_s, render_s, out)
    return summary


def _largest(tet_fragment, count: int = 5) -> list[int]:
    """Tet counts of the biggest fragments (debris shows up as a long tail of ones)."""
    import numpy as np

    return sorted(np.bincount(tet_fragment).tolist(), reverse=True)[:count]


def _summary_head(spec, runtime, world) -> dict:
    import taichi as ti

    return {
        "scene": spec.name, "preset": spec.preset, "seed": spec.seed, "arch": runtime.arch,
        "precision": runtime.precision, "threads": runtime.threads, "taichi": ".".join(map(str, ti.__version__)),
        "n_vertices": world.mesh.n_vertices, "n_tets": world.mesh.n_tets, "n_edges": world.graph.n_edges,
        "frames": spec.frames, "fps": spec.fps, "dt": spec.dt, "substeps_per_frame": spec.substeps_per_frame,
        "colliders": [{"name": c.name, "shape": c.shape, "size": list(c.size or ()), "rotation": list(c.rotation)}
                      for c in spec.colliders],
        "status": "running", "per_frame": [],
    }


def _finish(summary, world, started, sim_s, render_s, out: Path) -> None:
    done = len(summary["per_frame"])
    wall = time.perf_counter() - started
    summary.update({
        "frames_written": done, "broken_edges": world.broken_edges,
        "fragments": summary["per_frame"][-1]["fragments"] if done else 1, "n_nodes_final": world.n_nodes,
        "steps": world.step_index, "newton_iters": world.solver.total_newton_iters, "cg_iters": world.solver.total_cg_iters,
        "unconverged_steps": world.solver.unconverged_steps, "substepped_steps": world.solver.substepped_steps,
        "separated_step": world.separated_at[0] if world.separated_at else None,
        "separated_time": round(world.separated_at[1], 9) if world.separated_at else None,
        "wall_s": round(wall, 3), "sim_s": round(sim_s, 3), "render_s": round(render_s, 3),
        "s_per_frame": round(wall / max(done, 1), 4),
    })
    # per_frame last, so the headline numbers are at the top of the file
    summary["per_frame"] = summary.pop("per_frame")
    write_json(out / "summary.json", summary)
