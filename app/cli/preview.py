"""`fissure preview SCENE`: the objects at rest coloured by edge strength (app.run.preview), and
`--watch`, which renders again whenever the scene file or a file it uses is saved."""
from __future__ import annotations

import sys
import time
from pathlib import Path

from fissure.app.errors import UserError
from fissure.app.paths import unusable_name
from fissure.app.scene.overrides import add_set_flag

POLL_S = 0.3


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "preview", help="render a scene at rest coloured by edge strength (impurities, fibres)",
        description="Render the objects of a scene at rest, their surface coloured by the strength of its edges "
                    "(impurity layers and the random graph applied), fibres as strokes, with a legend; print a "
                    "one-line histogram of the strengths. --watch renders again on every save of the scene or "
                    "its images.")
    p.add_argument("scene", metavar="SCENE", help="a built-in scene name or a .toml file")
    p.add_argument("--preset", default=None, help="apply this preset (default: the scene's default_preset)")
    add_set_flag(p)
    p.add_argument("--out", default=None, help="the PNG to write (default: out/SCENE/preview.png)")
    p.add_argument("--res", default="640x480", help="image size WxH (default 640x480)")
    p.add_argument("--cut", default=None, metavar="AXIS=VALUE",
                   help="show a section: only the tets below the plane, e.g. x=0.1 (the cut face looks inside)")
    p.add_argument("--watch", action="store_true", help="render again whenever the scene or a file it uses is saved")
    p.add_argument("--seed", type=int, default=None, help="random seed (overrides the scene)")
    p.set_defaults(handler=run_preview)


def watched_files(spec) -> list[Path]:
    """The scene file and every file it reads: impurity images and slices, fibre images, meshes,
    surfaces and outline images."""
    from fissure.app.build.images import slice_paths

    files = [spec.source]
    for obj in spec.objects:
        files.extend(f for f in (obj.mesh, obj.surface, obj.outline_image) if f is not None)
        if obj.fibre is not None and obj.fibre.image is not None:
            files.append(obj.fibre.image)
        for layer in obj.impurity:
            if layer.image is not None:
                files.append(layer.image)
            elif layer.slices is not None:
                files.extend(slice_paths(layer.slices, spec.source.parent, "slices"))
    return files


def _stamp(files) -> tuple:
    out = []
    for f in files:
        try:
            st = Path(f).stat()
            out.append((str(f), st.st_mtime_ns, st.st_size))
        except OSError:
            out.append((str(f), None, None))
    return tuple(out)


def _check_out(out: Path) -> None:
    """One line (UserError) if the picture could not be written at `out`, before it is rendered."""
    from fissure.app.run.outputs import check_output_folder

    if out.suffix.lower() != ".png":
        raise UserError(f"--out {out}: expected a .png file")
    check_output_folder(out.parent)
    why = unusable_name(out)
    if why:
        raise UserError(f"--out {str(out)!r}: not a usable file name ({why})")
    if out.is_dir():
        raise UserError(f"--out {out}: is a folder, expected a .png file")


def _render_once(args, res, cut) -> tuple:
    import cv2

    from fissure.app.run.preview import render_preview
    from fissure.app.scene.load import load_scene
    from fissure.render.atomic import write_bytes

    from fissure.app.run.guards import check_resources, frame_samples
    from fissure.app.runtime import init_taichi

    spec = load_scene(args.scene, args.settings).with_overrides(preset=args.preset, seed=args.seed, res=res)
    out = Path(args.out) if args.out else Path("out") / spec.name / "preview.png"
    _check_out(out)
    frame_samples(res, spec.render.supersample, f"--res {res[0]}x{res[1]}")
    check_resources(spec)  # (its frame buffers at this --res included)
    init_taichi("cpu", None, "f32")  # (once checked: a no-op on later renders of --watch)
    start = time.perf_counter()
    image, histogram, counts = render_preview(spec, res, cut)
    ok, data = cv2.imencode(".png", image[:, :, ::-1])
    try:
        write_bytes(out, data.tobytes())
    except OSError as err:
        raise UserError(f"--out {out}: cannot write there ({err.strerror or err})") from None
    print(histogram)
    print(f"preview: {counts['tets']} tets, {counts['edges']} edges, {counts['strokes']} fibre strokes -> {out} "
          f"({time.perf_counter() - start:.1f} s)", file=sys.stderr)
    return spec, out


def run_preview(args) -> int:
    from fissure.app.run.preview import Cut
    from fissure.app.scene.load import parse_res

    res = parse_res(args.res)
    cut = Cut.parse(args.cut) if args.cut is not None else None
    if not args.watch:
        _render_once(args, res, cut)
        return 0
    spec, _ = _render_once(args, res, cut)  # a first bad scene is an error, as without --watch
    files = watched_files(spec)
    seen = _stamp(files)
    print(f"watching {len(files)} files (Ctrl-C stops)", file=sys.stderr)
    try:
        while True:
            time.sleep(POLL_S)
            now = _stamp(files)
            if now == seen:
                continue
            seen = now
            try:
                spec, _ = _render_once(args, res, cut)
                files = watched_files(spec)
                seen = _stamp(files)
            except UserError as err:  # a half-saved or broken file: say so and keep watching
                print(f"fissure: error: {err} (still watching)", file=sys.stderr)
    except KeyboardInterrupt:
        print("fissure: stopped watching", file=sys.stderr)
        return 0
