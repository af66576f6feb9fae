"""Cold and warm start of `fissure run`: prints one JSON object.

    python tests/benchmarks/bench_cold_start.py [NAME ...] [--frames 2] [--checkout DIR]

For each built-in scene (default: all of them) at its quick preset, `fissure run NAME --preset
quick --frames 2` three times, each in a fresh process:

  cold_s          with an empty cache folder ($FISSURE_CACHE_DIR: no compiled kernels, no meshes),
                  what a new user's first run of that scene costs
  cold_kernels_s  with the meshes cached but no kernels: the compile alone
  warm_s          everything cached
  compile_note    whether the cold run said it was compiling (the progress line's note)

--checkout DIR runs another checkout's code (its app/, sim/, render/) with this interpreter, so
an older commit (a `git worktree`) is measured in the same sitting as this one. load_avg is the
1-minute load average before and after (the machine may be shared)."""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from checkout import environment, fissure_command, is_checkout

ROOT = Path(__file__).resolve().parents[2]
SCENES = sorted(p.stem for p in (ROOT / "assets" / "scenes").glob("*.toml"))


def timed_run(checkout: Path, scene: str, frames: int, cache: Path, out: Path) -> tuple[float, str]:
    env = environment(checkout, dict(os.environ, FISSURE_CACHE_DIR=str(cache)))
    env.pop("TI_OFFLINE_CACHE_FILE_PATH", None)
    cmd = [*fissure_command(checkout), "run", scene, "--preset", "quick", "--frames", str(frames),
           "--out", str(out), "--force"]
    start = time.perf_counter()
    done = subprocess.run(cmd, cwd=checkout, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"bench_cold_start: {scene}: `fissure run` failed: {done.stderr.strip()[-400:]}")
    return wall, done.stderr


def measure(checkout: Path, scene: str, frames: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="fissure-cold-") as tmp:
        cache, out = Path(tmp) / "cache", Path(tmp) / "out"
        cold, log = timed_run(checkout, scene, frames, cache, out)
        for entry in cache.iterdir():  # keep the meshes, drop the kernels
            if entry.name != "meshes":
                shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
        cold_kernels, _ = timed_run(checkout, scene, frames, cache, out)
        warm, _ = timed_run(checkout, scene, frames, cache, out)
    return {"cold_s": round(cold, 2), "cold_kernels_s": round(cold_kernels, 2), "warm_s": round(warm, 2),
            "compile_note": "compiling kernels" in log}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="*", metavar="NAME", help="built-in scenes (default: all)")
    parser.add_argument("--frames", type=int, default=2, help="frames per run (default 2)")
    parser.add_argument("--checkout", type=Path, default=ROOT, help="the checkout whose code runs (default: this one)")
    args = parser.parse_args(argv)
    unknown = [s for s in args.scenes if s not in SCENES]
    if unknown:
        parser.error(f"unknown scene {unknown[0]!r}: expected one of {', '.join(SCENES)}")
    checkout = args.checkout.resolve()
    if not is_checkout(checkout):
        parser.error(f"--checkout {args.checkout}: expected a fissure checkout (app/__main__.py)")
    load_before = os.getloadavg()[0]
    scenes = {}
    for scene in args.scenes or SCENES:
        scenes[scene] = measure(checkout, scene, args.frames)
        print(f"{scene}: {scenes[scene]}", file=sys.stderr)
    result = {"checkout": str(checkout), "frames": args.frames, "scenes": scenes,
              "max_cold_s": max(r["cold_s"] for r in scenes.values()),
              "max_warm_s": max(r["warm_s"] for r in scenes.values()),
              "load_avg": [round(load_before, 2), round(os.getloadavg()[0], 2)]}
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
