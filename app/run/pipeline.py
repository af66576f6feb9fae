"""One run: scene -> world -> per-frame fragment files -> PNG frames -> summary.json.

Frame k is the state at time k / fps (frame 0 is the rest state). Every output file is written
under a temporary name and renamed, so an interrupted run leaves only complete files, the
summary says how far it got, and checkpoint.npz lets `--resume` go on from there (app.run.checkpoint).
Where a run writes, and what happens to an earlier run in the folder: app.run.outputs."""
from __future__ import annotations

import contextlib
import sys
import time
from pathlib import Path

from fissure.app.build import render_surface
from fissure.app.build.inputs import build_inputs, build_world
from fissure.app.errors import RunFailed, Terminated, UserError
from fissure.app.run import checkpoint, kernel_sets, outputs
from fissure.app.run import render_settings as look
from fissure.app.run.clamps import clamps as clamp_boxes
from fissure.app.run.collider_mesh import collider_frame
from fissure.app.run.curves import frame_measures, write_curves
from fissure.app.run.fragments import fragment_frame
from fissure.app.run.progress import LongRunWatch, Progress
from fissure.app.run.tet_file import TET_VTU, write_tets
from fissure.render.atomic import write_json
from fissure.sim.phases import SPANS

FRAME_PNG = "frames/{:04d}.png"
FRAGMENT_PLY = "fragments/{:04d}.ply"
COLLIDER_PLY = "colliders/{:04d}.ply"


class CallerStopped(KeyboardInterrupt):
    """The caller's `on_frame` raised `error`: the run stops as if interrupted (its frames so far
    kept, the summary saying `interrupted`), and the API raises `error` again."""

    def __init__(self, error: BaseException):
        super().__init__(str(error))
        self.error = error


def run_scene(spec, out: Path, runtime, quiet: bool = False, force: bool = False, resume: bool = False,
              tets: bool = False, on_frame=None) -> dict:
    """Simulate and render `spec` into `out` (app.run.outputs says where exactly: an earlier run
    there needs `force`, and survives until this one is complete; one run at a time holds the
    folder); with `resume`, continue the run whose checkpoint is there; with `tets`, write each
    frame's tets too (app.run.tet_file); `on_frame(frame, frames, record)` after each frame's
    files are written (an exception from it stops the run: CallerStopped)."""
    with outputs.folder_lock(out):
        return _run_scene(spec, out, runtime, quiet, force, resume, tets, on_frame)


def _run_scene(spec, out: Path, runtime, quiet: bool, force: bool, resume: bool, tets: bool = False,
               on_frame=None) -> dict:
    from fissure.sim.errors import BlowUp

    target = outputs.plan(out, force, resume)
    inputs = build_inputs(spec)  # bad meshes and constraints fail here, before anything is written
    world = build_world(spec, inputs)
    bend = _bend_tracker(spec, inputs.mesh)
    key = checkpoint.fingerprint(spec, runtime)
    first, summary, timings = 0, None, {"sim_s": 0.0, "render_s": 0.0, "wall_s": 0.0}
    if target.resume_from is not None:
        first, summary, timings = _resume(target.resume_from, key, world)
        if bend is not None:
            bend.restore(summary)
    started = time.perf_counter() - timings["wall_s"]
    look_settings = look.render_settings(spec, inputs.mesh)
    embedded = render_surface.embedded_surface(spec, inputs.mesh)
    clamps = clamp_boxes(inputs.constraints, inputs.mesh, spec.render.clamp_style) if spec.render.clamps else []
    field_records = look.field_records(spec, inputs.mesh)
    fields = look.fields_of(field_records)  # what render.json's records give a re-render, too
    try:
        outputs.prepare(target)
        look.save(target.work, *look_settings, fields=field_records, materials=list(spec.materials))
    except OSError as err:
        raise UserError(f"--out {out}: cannot write there ({err.strerror or err})") from None
    for warning in inputs.mesh.warnings:  # (once nothing can refuse the run: an error stays one line)
        print(f"fissure: warning: {warning}", file=sys.stderr)
    if summary is None:
        summary = _summary_head(spec, runtime, world)
    summary["frames"] = spec.frames
    progress = Progress(spec.frames, f"{spec.name}", quiet)
    kernels = kernel_sets.kernel_set(world, runtime)
    cache_note = None if kernel_sets.compiled(runtime.cache_dir, kernels) else runtime.cache_dir
    if first:
        progress.message(f"{spec.name}: resuming at frame {first} of {spec.frames}")
    schedule = checkpoint.Schedule(spec.checkpoint_every)
    frame_seconds: list[float] = []
    watch = LongRunWatch()
    frame = first

    def where() -> str:  # (--resume is named only once there is a checkpoint to continue from)
        resumable = (target.work / outputs.CHECKPOINT).is_file()
        return f"{target.work}" + (f" (the earlier run in {out} is as it was"
                                   f"{'; --resume continues this one' if resumable else ''})" if target.staged else "")

    done = first  # frames whose files are all written (a stop in a checkpoint write comes after one)
    try:
        for frame in range(first, spec.frames):
            t0 = time.perf_counter()
            record = _write_frame(world, inputs, spec, frame, target.work, look_settings, fields, bend,
                                  _step_reporter(progress, world, frame, first, cache_note, watch,
                                                 spec.frames - frame - 1), embedded, clamps, tets)
            done = frame + 1
            t1 = time.perf_counter()
            if frame == max(first, 1):  # its kernels are compiled (Taichi writes them to the cache at exit)
                kernel_sets.record(runtime.cache_dir, kernels)
            if bend is not None:
                summary.update(bend.summary())
            timings["sim_s"] += record["sim_s"]
            timings["render_s"] += record["render_s"]
            summary["per_frame"].append(record)
            progress.update(frame + 1, f"fragments {record['fragments']} broken {record['broken_edges']}")
            _tell_caller(on_frame, frame, spec.frames, record)
            if frame > 0:
                frame_seconds.append(t1 - t0)
                warning = watch.frame(frame_seconds, spec.frames - frame - 1)
                if warning:
                    print(warning, file=sys.stderr)
            if frame < spec.frames - 1 and schedule.due(frame):
                timings["wall_s"] = time.perf_counter() - started
                schedule.write(t1 - t0, target.work / outputs.CHECKPOINT, frame, world, summary, timings, key)
        summary["status"] = "complete"
    except OSError as err:  # the disk filled up, a folder went read-only under the run
        summary["status"] = "failed"
        with contextlib.suppress(OSError):
            _finish(summary, world, started, timings, target.work)
        raise RunFailed(f"cannot write {err.filename or out} ({err.strerror or err}) {_when(frame, done)}; "
                        f"frames 0..{done - 1} are in {where()}") from None
    except BlowUp as err:
        summary["status"] = "failed"
        _finish(summary, world, started, timings, target.work)
        raise RunFailed(f"{err}; frames 0..{done - 1} are in {where()}") from None
    except KeyboardInterrupt as stop:
        what = "terminated" if isinstance(stop, Terminated) else "interrupted"
        summary["status"] = what
        _finish(summary, world, started, timings, target.work)
        progress.message(f"{what} {_when(frame, done)} (t = {world.time:.3f} s); frames 0..{done - 1} are in {where()}")
        raise
    _finish(summary, world, started, timings, target.work)
    (target.work / outputs.CHECKPOINT).unlink(missing_ok=True)
    if target.staged:
        outputs.replace_earlier_run(target)
    return summary


def _tell_caller(on_frame, frame: int, frames: int, record: dict) -> None:
    if on_frame is None:
        return
    try:
        on_frame(frame, frames, record)
    except Exception as err:  # (KeyboardInterrupt goes through as itself)
        raise CallerStopped(err) from err


def _when(frame: int, done: int) -> str:
    """When a run stopped, for its message: within frame `frame`, or after it (in its checkpoint)."""
    return f"while writing the checkpoint after frame {frame}" if done > frame else f"during frame {frame}"


def _resume(path: Path, key: str, world) -> tuple[int, dict, dict]:
    """Put `world` where the checkpoint left it; (next frame, summary so far, timings)."""
    from fissure.sim.world.checkpoint import restore_world

    saved = checkpoint.load(path)
    if saved.fingerprint != key:
        raise UserError(f"--resume: {path} was written for another scene, input file, override or version of "
                        f"fissure than this run; --force starts the run over")
    restore_world(world, saved.state)
    summary = saved.summary
    summary["resumed_at_frames"] = summary.get("resumed_at_frames", []) + [saved.frame + 1]
    return saved.frame + 1, summary, saved.timings


def _bend_tracker(spec, mesh):
    """The `[measure]` bend angle's tracker (app.run.bend), or None; one line if the end segments
    along the axis hold too few nodes or overlap."""
    if not spec.measure.bend_axis:
        return None
    import numpy as np

    from fissure.app.run.bend import BendTracker, end_segments

    length = spec.measure.bend_end_length
    low, high = end_segments(mesh.X, spec.measure.bend_axis, length)
    if low.sum() < 3 or high.sum() < 3 or (low & high).any():
        extent = float(np.ptp(mesh.X[:, "xyz".index(spec.measure.bend_axis)]))
        raise UserError(f"{spec.source.name}: measure.bend_end_length = {length}: the two end segments along "
                        f"{spec.measure.bend_axis} (the scene is {extent:.4g} m long that way) must hold 3 nodes "
                        f"or more each and not overlap ({int(low.sum())} and {int(high.sum())} nodes)")
    return BendTracker(spec.measure.bend_axis, length)


def _step_reporter(progress: Progress, world, frame: int, first: int, cache_dir: str | None,
                   long_run: LongRunWatch, frames_after: int):
    """What _write_frame calls around each step: progress inside the frame, for the run's first
    step the note that it compiles the kernels (into cache_dir; None: they are cached), and the
    warning of a run that will take hours (`frames_after` frames follow this one)."""
    start = time.perf_counter()
    counts = _solver_counts(world)

    @contextlib.contextmanager
    def around(k: int, n: int):
        first_step = frame == max(first, 1) and k == 0
        watch = progress.compiling(cache_dir) if (first_step and cache_dir) else contextlib.nullcontext()
        t0 = time.perf_counter()
        with watch:
            yield
        if not first_step:
            warning = long_run.step(time.perf_counter() - t0, n - k - 1 + n * frames_after)
            if warning:
                print(warning, file=sys.stderr)
        now = _solver_counts(world)
        progress.step(frame, k + 1, n, now["newton_iters"] - counts["newton_iters"],
                      now["cg_iters"] - counts["cg_iters"], start)

    return around


def _write_frame(world, inputs, spec, frame: int, work: Path, look_settings, fields=None, bend=None,
                 around_step=None, embedded=None, clamps=(), tets=False) -> dict:
    """Step to frame `frame` (frame 0 is the rest state), write its files; its summary record.
    `around_step(k, n)`, a context manager, wraps step k of the frame's n (progress); `embedded`:
    the render surface (app.build.render_surface), None for the tets' own; `clamps`: the
    constraints drawn (app.run.clamps); `tets`: write the frame's tets (app.run.tet_file)."""
    from fissure.render.fragfile import write_fragments
    from fissure.render.imageio import write_png
    from fissure.render.renderer import render_frame
    from fissure.sim.phases import clock

    camera, light, style, res = look_settings
    t0 = time.perf_counter()
    phases = clock.totals()
    counts = _solver_counts(world)
    if frame > 0:
        n = spec.substeps_per_frame
        for k in range(n):
            with around_step(k, n) if around_step is not None else contextlib.nullcontext():
                world.step()
            if bend is not None:
                bend.after_step(world)
    with clock.phase("frame_readback"):
        state = world.frame_state()
        measured = frame_measures(world)
    t1 = time.perf_counter()
    with clock.phase("fragment_files"):
        frag = fragment_frame(state, frame, embedded)
        write_fragments(work / FRAGMENT_PLY.format(frame), frag)
        shapes = None
        if inputs.terms.get("colliders") or clamps or spec.props:
            shapes = collider_frame(inputs.terms.get("colliders") or (), state.time, frame, clamps, spec.props)
            write_fragments(work / COLLIDER_PLY.format(frame), shapes)
        if tets:
            write_tets(work / TET_VTU.format(frame), world.tet_state())
    with clock.phase("render"):
        image = render_frame(frag, camera, light, style, res, colliders=shapes, fields=fields)
    with clock.phase("fragment_files"):
        write_png(work / FRAME_PNG.format(frame), image)
    t2 = time.perf_counter()
    phases = clock.since(phases, clock.totals())
    extra = {} if bend is None else {"bend_angle": round(bend.angle(state), 4)}
    extra.update({k: v - counts[k] for k, v in _solver_counts(world).items()})
    return {"frame": frame, "time": round(state.time, 9), "fragments": state.n_fragments,
            "broken_edges": state.broken_edges, "plastic_tets": state.plastic_tets, "nodes": world.n_nodes,
            "largest_fragments": _largest(state.tet_fragment),
            "collider_centers": [c.center_at(state.time).round(9).tolist() for c in inputs.terms["colliders"]],
            **measured, **extra, "sim_s": round(t1 - t0, 4), "render_s": round(t2 - t1, 4), "phases_s": _phase_record(phases, t2 - t0)}


def _phase_record(phases: dict, seconds: float) -> dict:
    """A frame's seconds per phase (sim.phases), with `other` what no phase holds (the solver's
    own host work and kernels outside the phases, Python) and the spans last."""
    spans = phases.pop(SPANS, {})
    record = {k: round(v, 4) for k, v in sorted(phases.items(), key=lambda kv: -kv[1])}
    record["other"] = round(max(seconds - sum(phases.values()), 0.0), 4)
    if spans:
        record[SPANS] = {k: round(v, 4) for k, v in spans.items()}
    return record


def _solver_counts(world) -> dict:
    """The solver's running counts that a frame's record gives its own share of."""
    s = world.solver
    return {"newton_iters": s.total_newton_iters, "cg_iters": s.total_cg_iters,
            "unconverged_steps": s.unconverged_steps, "substepped_steps": s.substepped_steps}


def _largest(tet_fragment, count: int = 5) -> list[int]:
    """Tet counts of the biggest fragments (debris shows up as a long tail of ones)."""
    import numpy as np

    return sorted(np.bincount(tet_fragment).tolist(), reverse=True)[:count]


def _summary_head(spec, runtime, world) -> dict:
    import taichi as ti

    return {
        "scene": spec.name, "preset": spec.preset, "settings": list(spec.settings), "seed": spec.seed, "arch": runtime.arch,
        "precision": runtime.precision, "threads": runtime.threads, "taichi": ".".join(map(str, ti.__version__)),
        "n_vertices": world.mesh.n_vertices, "n_tets": world.mesh.n_tets, "n_edges": world.graph.n_edges,
        "frames": spec.frames, "fps": spec.fps, "dt": spec.dt, "substeps_per_frame": spec.substeps_per_frame,
        "colliders": [{"name": c.name, "shape": c.shape, "size": list(c.size or ()), "rotation": list(c.rotation)}
                      for c in spec.colliders],
        "status": "running", "per_frame": [],
    }


def _finish(summary, world, started, timings, out: Path) -> None:
    done = len(summary["per_frame"])
    wall = time.perf_counter() - started
    summary.update({
        "frames_written": done, "broken_edges": world.broken_edges,
        "fragments": summary["per_frame"][-1]["fragments"] if done else 1, "n_nodes_final": world.n_nodes,
        "steps": world.step_index, "newton_iters": world.solver.total_newton_iters, "cg_iters": world.solver.total_cg_iters,
        "unconverged_steps": world.solver.unconverged_steps, "substepped_steps": world.solver.substepped_steps,
        "separated_step": world.separated_at[0] if world.separated_at else None,
        "separated_time": round(world.separated_at[1], 9) if world.separated_at else None,
        "wall_s": round(wall, 3), "sim_s": round(timings["sim_s"], 3), "render_s": round(timings["render_s"], 3),
        "s_per_frame": round(wall / max(done, 1), 4),
    })
    # per_frame last, so the headline numbers are at the top of the file
    summary["per_frame"] = summary.pop("per_frame")
    write_json(out / "summary.json", summary)
    write_curves(out, summary["per_frame"])
