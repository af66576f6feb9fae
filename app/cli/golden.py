"""`fissure golden make SCENE --out DIR ...` and `fissure golden check DIR`: golden tests of a
user's own scene (app.golden)."""
from __future__ import annotations

import sys
from pathlib import Path

from fissure.app.scene.overrides import add_set_flag


def register(subparsers) -> None:
    golden = subparsers.add_parser("golden", help="golden-image tests of your own scenes (make, check)",
                                   description="Keep frames of a scene as a golden test, and check them "
                                               "against a new run (docs/pipeline.md#your-own-golden-tests).")
    sub = golden.add_subparsers(dest="golden_command", metavar="make|check", parser_class=type(golden))
    sub.required = True
    make = sub.add_parser("make", help="run a scene and keep its frames as a golden test",
                          description="Run SCENE on the CPU and keep its frames, with the recipe that made them, "
                                      "in DIR (golden.json, manifest.json, NNNN.png).")
    make.add_argument("scene", metavar="SCENE", help="a built-in scene name or a .toml file")
    make.add_argument("--out", required=True, metavar="DIR", help="the golden test's folder, e.g. tests/golden/NAME")
    make.add_argument("--preset", default=None, help="quick, full, ... (default: the scene's default_preset)")
    make.add_argument("--frames", type=int, default=None, help="frames to run (default: the scene's and preset's)")
    make.add_argument("--keep", default=None, metavar="K,K,...", help="the frames kept (default: every frame)")
    make.add_argument("--res", default=None, help="image size WxH (default: the scene's)")
    make.add_argument("--seed", type=int, default=None, help="random seed (default: the scene's)")
    make.add_argument("--precision", default="f32", help="f32 (default) or f64")
    make.add_argument("--force", action="store_true", help="replace the golden test in DIR")
    make.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_set_flag(make)
    make.set_defaults(handler=make_command)
    check = sub.add_parser("check", help="run a golden test's scene again and compare its frames",
                           description="Run the recipe in DIR again and compare each kept frame: bit for bit "
                                       "under the Taichi version that made them, by the tolerance rule otherwise. "
                                       "Exit status 1 if a frame differs.")
    check.add_argument("dir", metavar="DIR", help="a folder written by `fissure golden make`")
    check.add_argument("--diff", default=None, metavar="DIR2", help="where the difference images of failed frames "
                                                                   "go (default: a temporary folder)")
    check.add_argument("--quiet", action="store_true", help="no progress on stderr")
    check.set_defaults(handler=check_command)


def make_command(args) -> int:
    from fissure.app import golden
    from fissure.app.runtime import check_settings

    check_settings("cpu", None, args.precision)
    recipe = golden.make(args.scene, Path(args.out), keep=args.keep, force=args.force, quiet=args.quiet,
                         precision=args.precision, preset=args.preset, set=args.settings, frames=args.frames,
                         res=args.res, seed=args.seed)
    print(f"golden {args.out}: kept frames {', '.join(map(str, recipe.keep))} of {recipe.scene}", file=sys.stderr)
    return 0


def check_command(args) -> int:
    from fissure.app import golden

    report = golden.check(Path(args.dir), diff_dir=args.diff, quiet=args.quiet)
    print("\n".join(report.lines()))
    if not report.passed:
        failed = sum(not f.passed for f in report.frames)
        raise golden.GoldenMismatch(f"golden check {args.dir}: {failed} of {len(report.frames)} frames differ")
    return 0
