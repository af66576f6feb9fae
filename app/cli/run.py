"""`fissure run SCENE ...` (simulate and render) and `fissure render DIR` (re-render from files)."""
from __future__ import annotations

import os
from pathlib import Path

from fissure.app.scene.overrides import add_set_flag


def _runtime_flags(parser) -> None:
    parser.add_argument("--arch", default="cpu", help="cpu (default), gpu (CUDA/Vulkan, error if none) or auto")
    parser.add_argument("--threads", type=int, default=None, help="CPU threads (default: all cores)")
    parser.add_argument("--precision", default="f32", help="f32 (default) or f64")


def register(subparsers) -> None:
    run = subparsers.add_parser("run", help="simulate a scene and render its frames",
                                description="Simulate a scene; write fragments/NNNN.ply, frames/NNNN.png and "
                                            "summary.json into the output folder.")
    run.add_argument("scene", metavar="SCENE", help="a built-in scene name (see `fissure scenes`) or a .toml file")
    run.add_argument("--out", default=None, help="output folder (default: out/SCENE)")
    run.add_argument("--frames", type=int, default=None, help="number of frames (overrides the scene and preset)")
    run.add_argument("--res", default=None, help="image size WxH, e.g. 640x480 (overrides the scene and preset)")
    run.add_argument("--seed", type=int, default=None, help="random seed (overrides the scene)")
    run.add_argument("--preset", default=None, help="quick or full (default: the scene's default_preset)")
    run.add_argument("--quiet", action="store_true", help="no progress on stderr")
    run.add_argument("--force", action="store_true",
                     help="replace the run already in the output folder (it stays until this one is complete)")
    run.add_argument("--resume", action="store_true",
                     help="continue the interrupted run in the output folder from its checkpoint")
    run.add_argument("--checkpoint-every", type=int, default=None, metavar="K",
                     help="write checkpoint.npz every K frames, 0 for never (default: each frame while cheap)")
    run.add_argument("--max-memory", default=None,
                     help="refuse a run that would need more memory than this, e.g. 8G (default: what is free)")
    add_set_flag(run)
    run.add_argument("--video", action="store_true",
                     help="once the run is complete, write its frames as OUT/video.mp4 at the scene's fps")
    run.add_argument("--export", action="append", default=[], metavar="FORMAT",
                     help="once the run is complete, export its frames (obj, glb, vtu or usd) into OUT/exports; "
                          "may be given more than once; vtu also writes each frame's tets (OUT/tets)")
    _runtime_flags(run)
    run.set_defaults(handler=run_command)

    render = subparsers.add_parser("render", help="re-render the frames of a run from its fragment files",
                                   description="Render DIR/fragments/*.ply into DIR/frames/*.png again, with the "
                                               "camera and look recorded in DIR/render.json.")
    render.add_argument("dir", metavar="DIR", help="output folder of an earlier `fissure run`")
    render.add_argument("--res", default=None, help="image size WxH (default: the run's)")
    render.add_argument("--quiet", action="store_true", help="no progress on stderr")
    render.add_argument("--video", action="store_true", help="also write the frames as DIR/video.mp4")
    render.add_argument("--camera", nargs="+", default=None, metavar="KEY=VALUE",
                        help="change the recorded camera: position=x,y,z target=x,y,z up=x,y,z fov=DEG")
    render.add_argument("--out", default=None, metavar="DIR2",
                        help="write the frames (and the video) into DIR2/frames instead, leaving DIR's alone")
    render.add_argument("--force", action="store_true", help="with --out: replace the frames already in DIR2")
    render.add_argument("--ray", default=None, metavar="ADDRESS",
                        help="render the frames as Ray tasks, --workers at once: 'local' starts a Ray instance "
                             "here, else a cluster's address (needs pip install 'fissure[ray]')")
    render.add_argument("--workers", type=int, default=None, help="with --ray: tasks at once (default: one per core)")
    _runtime_flags(render)
    render.set_defaults(handler=render_command)


def run_command(args) -> int:
    from fissure.app import api
    from fissure.app.run.guards import frame_samples
    from fissure.app.scene.load import parse_res

    res = parse_res(args.res) if args.res is not None else None
    scene = api.load(args.scene, preset=args.preset, set=args.settings, frames=args.frames, res=res, seed=args.seed,
                     checkpoint_every=args.checkpoint_every)
    if res is not None:
        frame_samples(res, scene.spec.render.supersample, f"--res {res[0]}x{res[1]}")
    out = Path(args.out) if args.out else Path("out") / scene.name
    run = api.run_strict(scene, out, force=args.force, resume=args.resume, arch=args.arch, threads=args.threads,
                  precision=args.precision, max_memory=args.max_memory, export=args.export, video=args.video,
                  quiet=args.quiet)
    if not args.quiet:
        import sys

        summary = run.summary
        print(f"{scene.name}: {summary['frames_written']} frames, {summary['fragments']} fragments, "
              f"{summary['broken_edges']} broken edges, {summary['wall_s']:.1f} s -> {out}", file=sys.stderr)
        missed = _unconverged_warning(scene.name, summary)
        if missed:
            print(missed, file=sys.stderr)
    return 0


def _unconverged_warning(name: str, summary: dict, shown: int = 8) -> str:
    """One line naming the frames whose steps ended above the Newton tolerance ('' if none): the
    frames are then less accurate than the solver settings ask, which a user should not miss."""
    if not summary["unconverged_steps"]:
        return ""
    frames = [f["frame"] for f in summary["per_frame"] if f["unconverged_steps"]]
    listed = ", ".join(map(str, frames[:shown])) + (", ..." if len(frames) > shown else "")
    return (f"{name}: warning: {summary['unconverged_steps']} of {summary['steps']} steps ended above the Newton "
            f"tolerance (frames {listed}; more [solver] newton_max_iters or a smaller dt helps)")


def render_command(args) -> int:
    from fissure.app.errors import UserError
    from fissure.app.run.outputs import folder_lock

    run_dir = Path(args.dir)
    if not run_dir.is_dir():
        raise UserError(f"{run_dir}: no such folder")
    with folder_lock(run_dir, f"render {run_dir}"):  # not while a run writes its frames
        return _render(args, run_dir)


def _render(args, run_dir: Path) -> int:
    from fissure.app.errors import UserError
    from fissure.app.run import render_settings as look
    from fissure.app.run.progress import Progress
    from fissure.app.runtime import check_settings, init_taichi
    from fissure.app.scene.load import parse_res

    camera, light, style, res, records = look.load_all(run_dir)
    if args.res is not None:
        res = parse_res(args.res)
    if args.camera:
        from fissure.app.run.camera_flag import changed_camera

        camera = changed_camera(camera, args.camera)
    target = _render_target(run_dir, args.out, args.force)
    from fissure.app.run.guards import check_render_memory

    check_render_memory(res, style.supersample)
    from fissure.app.run.outputs import numbered

    plys = numbered(run_dir / "fragments", ".ply")
    if not plys:
        raise UserError(f"{run_dir / 'fragments'}: no fragment files (NNNN.ply) to render")
    check_settings(args.arch, args.threads, args.precision)
    if args.workers is not None and (args.workers < 1 or args.ray is None):
        raise UserError(f"--workers {args.workers}: expected a positive integer, with --ray")
    if args.ray is None:
        init_taichi(args.arch, args.threads, args.precision)
    from fissure.render.errors import RenderFileError

    fields = look.fields_of(records)  # a steak's fat: its impurity image, as the run drew it

    progress = Progress(len(plys), f"render {run_dir.name}", args.quiet)
    # every frame under a temporary name first (the killed-run pattern the next run cleans up), then
    # all renamed: a fragment file that fails half way leaves the earlier frames as they were
    frames = target / "frames"
    frames.mkdir(parents=True, exist_ok=True)
    staged = [(frames / f".{ply.stem}.part{os.getpid()}.png", frames / f"{ply.stem}.png") for ply in plys]
    jobs = [(ply, run_dir / "colliders" / ply.name, tmp) for ply, (tmp, _final) in zip(plys, staged)]
    look_args = (camera, light, style, res, fields)
    try:
        if args.ray is None:
            for i, (ply, shapes, tmp) in enumerate(jobs):
                render_one(ply, shapes, tmp, *look_args)
                progress.update(i + 1)
        else:
            from fissure.app.run.ray_render import render_on_ray

            render_on_ray(jobs, look_args, args.ray, args.workers, (args.arch, args.threads, args.precision),
                          progress.update)
    except RenderFileError as err:
        raise UserError(f"{err} (no frame was replaced)") from None
    finally:
        if not all(tmp.is_file() for tmp, _final in staged):
            for tmp, _final in staged:
                tmp.unlink(missing_ok=True)
    for tmp, final in staged:
        os.replace(tmp, final)
    if target != run_dir:  # --out --force: no frame of the earlier render there is left over
        kept = {final for _tmp, final in staged}
        for old in numbered(frames, ".png"):
            if old not in kept:
                old.unlink()
    if args.video:
        from fissure.app.export.run_folder import open_run
        from fissure.app.run.video import write_video

        write_video(target, open_run(run_dir).fps)
    return 0


def render_one(ply: Path, shapes: Path, png: Path, camera, light, style, res, fields) -> None:
    from fissure.render.renderer import render_file

    render_file(ply, png, camera, light, style, res, colliders_path=shapes if shapes.is_file() else None, fields=fields)


def _render_target(run_dir: Path, out, force: bool) -> Path:
    """The folder whose frames/ a re-render writes: the run's, or --out's (refused if it holds
    frames, without --force, or is a file)."""
    from fissure.app.errors import UserError
    from fissure.app.run.outputs import numbered

    if out is None or Path(out).resolve() == run_dir.resolve():
        return run_dir
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: is a file, expected a folder")
    if numbered(out / "frames", ".png") and not force:
        raise UserError(f"--out {out}: holds frames already; --force replaces them")
    return out
