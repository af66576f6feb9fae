"""Wall time of the test suite's tiers: prints one JSON object.

    python tests/benchmarks/bench_suite.py [--tier fast|slow|all] [--warm] [--checkout DIR]

Runs `python -m pytest -q` over the checkout's tests/ (the fast tier is what `make test` and CI
run; slow is `-m slow`; all is both) in a fresh process with an empty cache folder
($FISSURE_CACHE_DIR: no compiled kernels, no meshes), as on a new machine, and with --warm once
more on the cache the first run left. Fields per run: wall_s, tests (passed + failed), failed,
and the pytest summary line; load_avg is the 1-minute load average before and after."""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from checkout import environment

ROOT = Path(__file__).resolve().parents[2]
MARKS = {"fast": "not slow", "slow": "slow", "all": "slow or not slow"}


def run_suite(checkout: Path, tier: str, cache: Path) -> dict:
    env = environment(checkout, dict(os.environ, FISSURE_CACHE_DIR=str(cache)))
    env.pop("TI_OFFLINE_CACHE_FILE_PATH", None)
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-m", MARKS[tier]], cwd=checkout, env=env,
                          capture_output=True, text=True)
    wall = time.perf_counter() - start
    lines = [line for line in done.stdout.splitlines() if line.strip()]
    summary = lines[-1].strip("= ") if lines else ""
    counts = {word: int(n) for n, word in re.findall(r"(\d+) (passed|failed|error)", summary)}
    return {"wall_s": round(wall, 1), "tests": counts.get("passed", 0) + counts.get("failed", 0),
            "failed": counts.get("failed", 0) + counts.get("error", 0), "summary": summary}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tier", choices=sorted(MARKS), default="fast", help="which tests (default: fast)")
    parser.add_argument("--warm", action="store_true", help="run once more with the kernels and meshes cached")
    parser.add_argument("--checkout", type=Path, default=ROOT, help="the checkout whose tests run (default: this one)")
    args = parser.parse_args(argv)
    checkout = args.checkout.resolve()
    if not (checkout / "tests" / "conftest.py").is_file():
        parser.error(f"--checkout {args.checkout}: expected a fissure checkout (tests/conftest.py)")
    load_before = os.getloadavg()[0]
    result = {"checkout": str(checkout), "tier": args.tier, "cores": os.cpu_count()}
    with tempfile.TemporaryDirectory(prefix="fissure-suite-") as cache:
        result["cold"] = run_suite(checkout, args.tier, Path(cache))
        if args.warm:
            result["warm"] = run_suite(checkout, args.tier, Path(cache))
    result["load_avg"] = [round(load_before, 2), round(os.getloadavg()[0], 2)]
    print(json.dumps(result))
    return 1 if any(result[k]["failed"] for k in ("cold", "warm") if k in result) else 0


if __name__ == "__main__":
    sys.exit(main())
