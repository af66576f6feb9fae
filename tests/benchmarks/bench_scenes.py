"""The built-in scenes' full presets against Mandal et al. 2022 (MIG 2022 supplement) Table 2:
prints one JSON object, and with --table the Markdown table docs/scenes.md shows.

    python tests/benchmarks/bench_scenes.py [NAME ...] [--time-frames K] [--table] [--checkout DIR]

For each scene (default: every built-in scene with a full preset): the full preset's tet count,
dt and materials (`fissure check NAME --preset full --json`), next to the paper's row; with
--time-frames K (K >= 2) also its measured simulation seconds per frame, the mean over frames 2..K
of `fissure run NAME --preset full --frames K` (frame 1 compiles the kernels), the whole run's
wall time per frame (set-up and rendering included), its solver counts and slowest frames, with
the machine's load average before and after. The paper's s/frame is from its GPU; ours from this machine's
CPU unless --arch says otherwise. --checkout DIR runs another checkout's code (its app/, sim/,
render/ and scenes) with this interpreter, so that old and new code are timed by the same script."""
import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from checkout import environment, fissure_command

ROOT = Path(__file__).resolve().parents[2]
# Table 2: tets, sec/frame, dt, density, Y (Pa, read as the slab does), nu; per material where two
TABLE2 = {
    "loaf": {"tets": 620_500, "s_per_frame": 4.57, "dt": 5e-3, "density": 1e3, "E": [1e9, 1e7], "nu": [0.4, 0.35]},
    "steak": {"tets": 186_100, "s_per_frame": 1.33, "dt": 5e-3, "density": 1e3, "E": [1e9], "nu": [0.4]},
    "log_dry": {"tets": 142_500, "s_per_frame": 1.09, "dt": 5e-3, "density": 1e3, "E": [1e10], "nu": [0.45]},
    "log_wet": {"tets": 142_500, "s_per_frame": 1.18, "dt": 5e-3, "density": 1e3, "E": [1e10], "nu": [0.45]},
    "pizza": {"tets": 106_600, "s_per_frame": 0.81, "dt": 5e-3, "density": 1e3, "E": [1e7], "nu": [0.4]},
    "gold_pure": {"tets": 83_800, "s_per_frame": 0.67, "dt": 5e-3, "density": 1e3, "E": [1e8], "nu": [0.2]},
    "gold_alloy": {"tets": 83_800, "s_per_frame": 0.73, "dt": 5e-3, "density": 1e3, "E": [1e8], "nu": [0.2]},
    "column": {"tets": 40_300, "s_per_frame": 0.31, "dt": 5e-3, "density": 1e3, "E": [1e10], "nu": [0.47]},
    "slab": {"tets": 84_300, "s_per_frame": 0.61, "dt": 5e-3, "density": 1e3, "E": [1e8], "nu": [0.45]},
    "slab_anisotropic": {"tets": 84_300, "s_per_frame": 0.65, "dt": 5e-3, "density": 1e3, "E": [1e8], "nu": [0.45]},
    "slab_impurities": {"tets": 84_300, "s_per_frame": 0.70, "dt": 5e-3, "density": 1e3, "E": [1e8], "nu": [0.45]},
    "tube": {"tets": 103_100, "s_per_frame": 0.78, "dt": 5e-3, "density": 1e3, "E": [1e8], "nu": [0.4]},
}


CHECKOUT = [ROOT]  # the code that runs (--checkout)


def fissure(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*fissure_command(CHECKOUT[0]), *args], cwd=CHECKOUT[0], env=environment(CHECKOUT[0]), capture_output=True, text=True)


def check(name: str) -> dict:
    done = fissure("check", name, "--preset", "full", "--json")
    if done.returncode != 0:
        return {"error": (done.stderr.strip() or done.stdout.strip()).splitlines()[-1]}
    report = json.loads(done.stdout)
    return {"tets": report["n_tets"], "dt": report["dt"],
            "materials": [{k: m[k] for k in ("name", "E", "nu", "density")} for m in report["materials"]]}


def timed(name: str, frames: int, arch: str) -> dict:
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        done = fissure("run", name, "--preset", "full", "--frames", str(frames), "--quiet", "--arch", arch,
                       "--out", str(Path(tmp) / name))
        if done.returncode != 0:
            return {"error": done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "failed"}
        summary = json.loads((Path(tmp) / name / "summary.json").read_text())
    per_frame = summary["per_frame"]
    sims = [f["sim_s"] for f in per_frame][1:]
    slowest = sorted(per_frame, key=lambda f: -f["sim_s"])[:3]
    return {"s_per_frame": round(sum(sims) / len(sims), 3), "frames": frames,
            # the whole run as a user waits for it: set-up, every frame's simulation and rendering
            "wall_s": summary["wall_s"], "wall_s_per_frame": round(summary["wall_s"] / frames, 3),
            "render_s": summary["render_s"], "newton_iters": summary["newton_iters"],
            "cg_iters": summary["cg_iters"], "broken_edges": summary["broken_edges"],
            "fragments": summary["fragments"],
            "slowest_frames": [{"frame": f["frame"], "sim_s": f["sim_s"]} for f in slowest],
            "load_avg": [round(load, 2), round(os.getloadavg()[0], 2)]}


def row(name: str, args) -> dict:
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=CHECKOUT[0], capture_output=True,
                            text=True).stdout.strip()
    out = {"scene": name, "commit": commit, "paper": TABLE2.get(name)}
    out["full"] = check(name)
    if args.time_frames >= 2 and "error" not in out["full"]:
        out["full"].update(timed(name, args.time_frames, args.arch))
    paper, full = out["paper"], out["full"]
    if paper and "tets" in full:
        out["tets_vs_paper"] = round(full["tets"] / paper["tets"] - 1.0, 4)
        rows = set(zip(paper["E"], paper["nu"]))  # every material is one of the paper's rows
        out["params_match"] = (full["dt"] == paper["dt"]
                               and all((m["E"], m["nu"]) in rows and m["density"] == paper["density"]
                                       for m in full["materials"]))
    return out


def table(rows: list) -> str:
    lines = ["| scene | tets (full) | Table 2 | difference | dt, E, nu, density as Table 2 | s/frame here | Table 2 s/frame |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        full, paper = r["full"], r["paper"] or {}
        if "error" in full:
            lines.append(f"| {r['scene']} | {full['error']} | | | | | |")
            continue
        diff = f"{100 * r['tets_vs_paper']:+.1f} %" if "tets_vs_paper" in r else ""
        match = {True: "yes", False: "**no**"}.get(r.get("params_match"), "")
        lines.append(f"| {r['scene']} | {full['tets']:,} | {paper.get('tets', 0):,} | {diff} | {match} | "
                     f"{full.get('s_per_frame', '')} | {paper.get('s_per_frame', '')} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="*", help="scene names (default: every built-in scene)")
    parser.add_argument("--time-frames", type=int, default=0, help="time this many full-preset frames (>= 2; 0: skip)")
    parser.add_argument("--arch", default="cpu")
    parser.add_argument("--table", action="store_true", help="also print the Markdown table")
    parser.add_argument("--checkout", type=Path, default=ROOT, help="run this checkout's code (default: this one)")
    args = parser.parse_args(argv)
    CHECKOUT[0] = args.checkout.resolve()
    sys.path.insert(0, str(ROOT))
    from fissure.app.scene.load import builtin_scenes

    names = args.scenes or [name for name, _, _ in builtin_scenes()]
    rows = [row(name, args) for name in names]
    print(json.dumps(rows))
    if args.table:
        print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
