"""A tear frame at a chosen resolution: prints one JSON object.

    python tests/benchmarks/bench_tear.py [NAME] [--cell-size 0.02] [--frames 3] [--checkout DIR]

Runs `fissure run` on a copy of a built-in scene (default log_dry) whose every `cell_size` is
the one given (log_dry: 0.04 m is its quick preset's 3,424 tets, 0.02 m about 23,600, 0.01125 m
the full preset's 142,340), and reports per frame the simulation seconds, Newton and CG
iterations, broken edges and fragments, from its summary.json. Frame 0 is the rest state and
frame 1 loads the kernels (a warm cache keeps that small); log_dry splits in frame 1 at 0.02 m.
Only scenes that name no files (images, meshes) can be copied this way.

--checkout DIR runs another checkout's code (its app/, sim/, render/) with this interpreter, so
an older commit (a `git worktree`) is measured in the same sitting as this one. load_avg is the
1-minute load average before and after (the machine may be shared)."""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from checkout import environment, fissure_command

ROOT = Path(__file__).resolve().parents[2]
NAMES_A_FILE = re.compile(r"""=\s*["'][^"']*\.(png|jpe?g|exr|obj|ply|stl|glb|msh|vtu|vtk)["']""", re.IGNORECASE)


def scene_at(checkout: Path, name: str, cell_size: float, folder: Path) -> Path:
    source = checkout / "assets" / "scenes" / f"{name}.toml"
    if not source.is_file():
        raise SystemExit(f"bench_tear: no built-in scene {name!r} in {checkout}")
    text = source.read_text()
    if NAMES_A_FILE.search(text):
        raise SystemExit(f"bench_tear: scene {name!r} names a file; expected one that names none (e.g. log_dry)")
    text, count = re.subn(r"^(\s*cell_size\s*=\s*)[0-9.eE+-]+", lambda m: f"{m.group(1)}{cell_size!r}", text, flags=re.M)
    if not count:
        raise SystemExit(f"bench_tear: scene {name!r} has no cell_size key to set")
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("name", nargs="?", default="log_dry")
    parser.add_argument("--cell-size", type=float, default=0.02)
    parser.add_argument("--frames", type=int, default=3)
    parser.add_argument("--checkout", type=Path, default=ROOT)
    args = parser.parse_args(argv)
    if args.cell_size <= 0 or args.frames < 2:
        raise SystemExit("bench_tear: --cell-size must be > 0 and --frames >= 2")
    checkout = args.checkout.resolve()
    load = [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory(prefix="fissure-tear-") as tmp:
        scene = scene_at(checkout, args.name, args.cell_size, Path(tmp))
        out = Path(tmp) / "out"
        cmd = [*fissure_command(checkout), "run", str(scene), "--preset", "quick", "--frames", str(args.frames),
               "--out", str(out), "--quiet"]
        start = time.perf_counter()
        done = subprocess.run(cmd, cwd=checkout, env=environment(checkout), capture_output=True, text=True)
        wall = time.perf_counter() - start
        if done.returncode != 0:
            raise SystemExit(f"bench_tear: `fissure run` failed: {done.stderr.strip()[-400:]}")
        summary = json.loads((out / "summary.json").read_text())
    load.append(os.getloadavg()[0])
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=checkout, capture_output=True, text=True).stdout.strip()
    frames = [{k: f[k] for k in ("frame", "sim_s", "newton_iters", "cg_iters", "broken_edges", "fragments")}
              for f in summary["per_frame"]]
    print(json.dumps({"scene": args.name, "cell_size": args.cell_size, "tets": summary["n_tets"], "commit": commit,
                      "wall_s": round(wall, 2), "frames": frames, "largest_fragments": summary["per_frame"][-1]["largest_fragments"][:3],
                      "load_avg": load}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
