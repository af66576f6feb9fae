"""Render benchmark: prints one JSON line with tris, res, supersample, ms_raster, ms_shade, ms_total
(warm: median of --frames renders after one that compiles the kernels).

ms_raster is the camera view (project, clear, rasterise); ms_shadow the same for the shadow map;
ms_shade the shading and resolve passes; ms_host the numpy preparation (normals, albedo, views);
ms_total one whole render_frame call.

    python tests/benchmarks/bench_render.py --tris 100000 --res 640x480 [--supersample 1]
    python tests/benchmarks/bench_render.py --run DIR [DIR ...] --res 1280x720

With --run, each run folder's own fragment files are drawn with its render.json's camera, light and
looks (as `fissure render` does, without writing PNGs): one JSON line per folder with its
triangles per frame and the median ms per frame over its frames (after one that compiles).
"""
import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))


def scene(n_tris: int, n_pieces: int = 8):
    """A ring of n_pieces UV spheres (fragments 0..n_pieces-1, the first one all crack faces)."""
    from fissure.render.primitives import merge, sphere

    n_lon = max(int(np.sqrt(n_tris / n_pieces)), 4)
    n_lat = max(round(n_tris / (n_pieces * 2 * n_lon)) + 1, 3)
    pieces = []
    for k in range(n_pieces):
        angle = 2 * np.pi * k / n_pieces
        centre = (1.2 * np.cos(angle), 0.6 + 0.1 * k, 1.2 * np.sin(angle))
        pieces.append(sphere(centre, 0.45, n_lat, n_lon, fragment=k, crack=int(k == 0)))
    return merge(*pieces)


def run_folder(run_dir: Path, res) -> dict:
    """Median ms per frame of drawing a run folder's fragment files with its own look."""
    from fissure.app.run import render_settings as look
    from fissure.render.fragfile import read_fragments
    from fissure.render.renderer import render_frame

    camera, light, style, _res, records = look.load_all(run_dir)
    fields = look.fields_of(records)
    frames = [read_fragments(p) for p in sorted((run_dir / "fragments").glob("[0-9][0-9][0-9][0-9].ply"))]
    render_frame(frames[0], camera, light, style, res, fields=fields)  # compiles
    ms = []
    for frame in frames:
        start = time.perf_counter()
        render_frame(frame, camera, light, style, res, fields=fields)
        ms.append(1e3 * (time.perf_counter() - start))
    return {"run": str(run_dir), "res": f"{res[0]}x{res[1]}", "frames": len(frames),
            "tris_per_frame": round(statistics.mean(len(f.faces) for f in frames)), "ms_per_frame": round(statistics.median(ms), 1)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tris", type=int, default=100_000)
    parser.add_argument("--res", default="640x480")
    parser.add_argument("--supersample", type=int, default=1)
    parser.add_argument("--shadow-map", type=int, default=1024)
    parser.add_argument("--frames", type=int, default=7)
    parser.add_argument("--arch", default="cpu")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--run", nargs="+", type=Path, default=None)
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.res.lower().split("x"))

    from fissure.app.runtime import init_taichi

    runtime = init_taichi(args.arch, args.threads, "f32")
    if args.run:
        for run_dir in args.run:
            print(json.dumps(run_folder(run_dir, (width, height)) | {"arch": runtime.arch}))
        return 0
    from fissure.render.camera import Camera, Light
    from fissure.render.renderer import Renderer
    from fissure.render.style import Style

    frame = scene(args.tris)
    camera, light = Camera((0.0, 2.2, 4.2), (0.0, 0.6, 0.0)), Light()
    style = Style(supersample=args.supersample, shadow_map=args.shadow_map)
    renderer = Renderer()
    start = time.perf_counter()
    renderer.render(frame, camera, light, style, (width, height))
    first_s = time.perf_counter() - start
    runs = []
    for _ in range(args.frames):
        timings = {}
        start = time.perf_counter()
        renderer.render(frame, camera, light, style, (width, height), timings=timings)
        timings["total"] = 1e3 * (time.perf_counter() - start)
        runs.append(timings)
    median = {name: round(statistics.median(run[name] for run in runs), 2) for name in runs[0]}
    print(json.dumps({
        "tris": len(frame.faces), "res": f"{width}x{height}", "supersample": args.supersample,
        "ms_raster": median["raster"], "ms_shade": median["shade"], "ms_total": median["total"],
        "ms_shadow": median["shadow"], "ms_host": median["host"], "shadow_map": args.shadow_map,
        "first_render_s": round(first_s, 2), "arch": runtime.arch, "frames": args.frames,
    }))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
