"""`fissure export DIR --format obj|glb|vtu|usd [--frames A:B] [--out PATH] [--force]`."""
from __future__ import annotations

from pathlib import Path

from fissure.app.export.exporter import FORMATS


def register(subparsers) -> None:
    export = subparsers.add_parser(
        "export", help="export a run's fragments as OBJ, GLB, VTU or USD",
        description="Export the fragment files of a finished or partly finished run (DIR/fragments/*.ply) "
                    "for other tools: OBJ or GLB per frame, VTU per frame with a PVD time series, or one "
                    "time-sampled USD stage.")
    export.add_argument("dir", metavar="DIR", help="output folder of `fissure run`")
    export.add_argument("--format", required=True, metavar="FORMAT", help=f"one of {', '.join(FORMATS)}")
    export.add_argument("--frames", default=None, metavar="A:B",
                        help="frames A to B-1 (A: and :B leave an end open; N alone is frame N; default: all)")
    export.add_argument("--out", default=None, metavar="PATH",
                        help="output folder (a .usd/.usda/.usdc file for usd; default: DIR/exports/FORMAT, "
                             "DIR/exports/fragments.usdc)")
    export.add_argument("--force", action="store_true", help="replace the files of an earlier export there")
    export.add_argument("--quiet", action="store_true", help="no progress on stderr")
    export.set_defaults(handler=export_command)


def export_command(args) -> int:
    import sys

    from fissure.app.export.exporter import export_run
    from fissure.app.run.progress import Progress

    bars = {}

    def progress(done, total):  # (the total is known once the run folder is read)
        bars.setdefault("bar", Progress(total, f"export {args.format}", args.quiet)).update(done)

    out = export_run(Path(args.dir), args.format, frames=args.frames, out=args.out, force=args.force,
                     progress=progress)
    if not args.quiet:
        print(f"export {args.format}: -> {out}", file=sys.stderr)
    return 0
