"""`fissure sweep SCENE [--seeds A:B] [--set KEY=V1,V2,...] --out DIR [--workers N | --ray ADDRESS]`."""
from __future__ import annotations

import sys
from pathlib import Path


def register(subparsers) -> None:
    sweep = subparsers.add_parser(
        "sweep", help="run the variants of a scene (seeds x values), one run folder each, with a table",
        description="Run SCENE once per variant (each seed of --seeds times each value of every --set), each "
                    "into DIR/vNNN, in local worker processes or as Ray tasks; then DIR/sweep.csv, sweep.json "
                    "and contact_sheet.png (docs/pipeline.md#sweeps).")
    sweep.add_argument("scene", metavar="SCENE", help="a built-in scene name or a .toml file")
    sweep.add_argument("--seeds", default=None, metavar="A:B",
                       help="the seeds A to B (both included), or seeds separated by commas (default: the scene's)")
    sweep.add_argument("--set", action="append", default=[], metavar="KEY=V1,V2,...", dest="settings",
                       help="a scene key and its values (one value: every variant's); repeatable: the variants "
                            "are every combination")
    sweep.add_argument("--out", default=None, metavar="DIR", help="output folder (default: out/SCENE_sweep)")
    sweep.add_argument("--workers", type=int, default=None, help="variants run at once (default: one per core)")
    sweep.add_argument("--ray", default=None, metavar="ADDRESS",
                       help="run the variants as Ray tasks: 'local' starts a Ray instance here, else a cluster's "
                            "address (needs pip install 'fissure[ray]')")
    sweep.add_argument("--frame", type=int, default=None, metavar="K",
                       help="the frame the contact sheet shows (default: each run's last)")
    sweep.add_argument("--preset", default=None, help="quick or full (default: the scene's default_preset)")
    sweep.add_argument("--frames", type=int, default=None, help="frames per run (default: the scene's and preset's)")
    sweep.add_argument("--res", default=None, help="image size WxH (default: the scene's)")
    sweep.add_argument("--precision", default="f32", help="f32 (default) or f64")
    sweep.add_argument("--force", action="store_true", help="replace the sweep already in DIR")
    sweep.add_argument("--quiet", action="store_true", help="no progress on stderr")
    sweep.set_defaults(handler=sweep_command)


def sweep_command(args) -> int:
    from fissure.app import sweep
    from fissure.app.run.progress import Progress
    from fissure.app.runtime import check_settings
    from fissure.app.scene.load import load_scene

    check_settings("cpu", None, args.precision)
    spec, variants = sweep.plan(sweep.SweepSpec(args.scene, preset=args.preset, frames=args.frames, res=args.res,
                                                precision=args.precision), args.seeds, args.settings)
    sweep.check_frame(spec, variants, args.frame)
    out = Path(args.out) if args.out else Path("out") / f"{load_scene(args.scene).name}_sweep"
    bar = Progress(len(variants), f"sweep {out.name}", args.quiet)

    def progress(done, total, row):
        bar.update(done, f"{row['variant']}: {row['status']}, {row['fragments']} fragments")

    rows = sweep.run_sweep(spec, variants, out, workers=args.workers, ray=args.ray, frame=args.frame,
                           force=args.force, progress=progress)
    if not args.quiet:
        print(f"sweep: {len(rows)} variants -> {out / sweep.TABLE_CSV}, {out / sweep.SHEET}", file=sys.stderr)
    return 0
