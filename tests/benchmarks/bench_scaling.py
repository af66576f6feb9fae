"""How a run's cost grows with the mesh: prints one JSON object.

    python tests/benchmarks/bench_scaling.py [NAME] [--cell-sizes 0.0437,0.0303,0.0215,0.01494]
                                             [--frames 6] [--checkout DIR]

Runs `fissure run` on copies of a built-in scene (default the slab) whose every `cell_size` is
one of those given (the slab: about 10k, 30k, 84k and 250k tets; 0.0215 m is its full preset),
each in a fresh process with the kernel cache warm (a first, unmeasured run at the smallest size
fills it), and reports per size:

  s_per_frame     mean wall seconds of frames 2 .. frames-1 (simulation and rendering; frame 0 is
                  the rest state and frame 1 loads the kernels)
  frames          per frame: seconds, Newton and CG iterations, broken edges, fragments
  phases_s        those frames' seconds by phase, summed (summary.json's per_frame[].phases_s:
                  docs/cli.md)
  peak_rss_mb     the run's peak resident memory (the whole process: Python, Taichi, buffers)
  bytes_per_tet   peak_rss over tets

and the fits over the sizes: the exponent b of s_per_frame = a tets^b (least squares in log-log)
and the marginal bytes per tet (the slope of peak_rss against tets). Only scenes that name no
files can be copied this way (bench_tear.py). --checkout DIR runs another checkout's code with this
interpreter, so an older commit is measured in the same sitting; load_avg is the 1-minute load
average before and after (the machine may be shared)."""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from checkout import environment, fissure_command

import numpy as np
from bench_tear import scene_at

ROOT = Path(__file__).resolve().parents[2]
SLAB_SIZES = "0.0437,0.0303,0.0215,0.01494"


def measured_run(checkout: Path, scene: Path, frames: int, out: Path) -> tuple[dict, float, float]:
    """(summary, wall seconds, peak RSS in MB) of `fissure run` in a fresh process."""
    cmd = [*fissure_command(checkout), "run", str(scene), "--preset", "quick", "--frames", str(frames),
           "--out", str(out), "--quiet", "--force"]
    start = time.perf_counter()
    with tempfile.TemporaryFile() as err:
        child = subprocess.Popen(cmd, cwd=checkout, env=environment(checkout), stdout=subprocess.DEVNULL, stderr=err)
        _, status, usage = os.wait4(child.pid, 0)
        child.returncode = os.waitstatus_to_exitcode(status)
        wall = time.perf_counter() - start
        if child.returncode != 0:
            err.seek(0)
            raise SystemExit(f"bench_scaling: `fissure run {scene.name}` failed: {err.read().decode()[-400:]}")
    return json.loads((out / "summary.json").read_text()), wall, usage.ru_maxrss / 1024.0


def size_record(summary: dict, wall: float, rss_mb: float) -> dict:
    measured = summary["per_frame"][2:]
    seconds = [f["sim_s"] + f["render_s"] for f in measured]
    phases: dict = {}
    for f in measured:
        for k, v in f.get("phases_s", {}).items():  # (older code: none)
            if k != "spans":
                phases[k] = phases.get(k, 0.0) + v
        for k, v in f.get("phases_s", {}).get("spans", {}).items():
            phases.setdefault("spans", {})
            phases["spans"][k] = phases["spans"].get(k, 0.0) + v
    spans = phases.pop("spans", {})
    phases = {k: round(v, 3) for k, v in sorted(phases.items(), key=lambda kv: -kv[1])}
    if spans:
        phases["spans"] = {k: round(v, 3) for k, v in spans.items()}
    return {
        "tets": summary["n_tets"], "s_per_frame": round(float(np.mean(seconds)), 3), "wall_s": round(wall, 2),
        "peak_rss_mb": round(rss_mb, 1), "bytes_per_tet": round(rss_mb * 2**20 / summary["n_tets"]),
        "frames": [{"frame": f["frame"], "s": round(f["sim_s"] + f["render_s"], 3), "newton_iters": f["newton_iters"],
                    "cg_iters": f["cg_iters"], "broken_edges": f["broken_edges"], "fragments": f["fragments"]}
                   for f in summary["per_frame"][1:]],
        "phases_s": phases,
    }


def fits(sizes: list[dict]) -> dict:
    tets = np.array([s["tets"] for s in sizes], dtype=float)
    seconds = np.array([s["s_per_frame"] for s in sizes])
    rss = np.array([s["peak_rss_mb"] for s in sizes]) * 2**20
    out = {}
    if len(sizes) >= 2:
        out["time_exponent"] = round(float(np.polyfit(np.log(tets), np.log(seconds), 1)[0]), 3)
        out["marginal_bytes_per_tet"] = round(float(np.polyfit(tets, rss, 1)[0]))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("name", nargs="?", default="slab")
    parser.add_argument("--cell-sizes", default=SLAB_SIZES, help="comma-separated cell sizes, m")
    parser.add_argument("--frames", type=int, default=6)
    parser.add_argument("--checkout", type=Path, default=ROOT)
    args = parser.parse_args(argv)
    try:
        cells = sorted((float(c) for c in args.cell_sizes.split(",")), reverse=True)
    except ValueError:
        raise SystemExit(f"bench_scaling: --cell-sizes {args.cell_sizes!r}: expected numbers separated by commas") from None
    if not cells or min(cells) <= 0 or args.frames < 3:
        raise SystemExit("bench_scaling: --cell-sizes must be > 0 and --frames >= 3")
    checkout = args.checkout.resolve()
    load = [os.getloadavg()[0]]
    sizes = []
    with tempfile.TemporaryDirectory(prefix="fissure-scaling-") as tmp:
        tmp = Path(tmp)
        warm = scene_at(checkout, args.name, cells[0], tmp)
        measured_run(checkout, warm, 2, tmp / "warm")  # kernels into the cache
        for cell in cells:
            scene = scene_at(checkout, args.name, cell, tmp)
            summary, wall, rss = measured_run(checkout, scene, args.frames, tmp / f"out{cell}")
            sizes.append({"cell_size": cell, **size_record(summary, wall, rss)})
            print(f"bench_scaling: {cell} m: {sizes[-1]['tets']} tets, {sizes[-1]['s_per_frame']} s/frame",
                  file=sys.stderr, flush=True)
    load.append(os.getloadavg()[0])
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=checkout, capture_output=True, text=True).stdout.strip()
    print(json.dumps({"scene": args.name, "commit": commit, "frames": args.frames, "sizes": sizes, **fits(sizes),
                      "load_avg": load}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
