"""Regenerate the golden frames that tests/test_golden.py compares against.

    .venv/bin/python assets/golden/make_golden.py            # every scene in GOLDENS
    .venv/bin/python assets/golden/make_golden.py steak      # one scene

Run it only after a deliberate change to the simulation or the renderer, look at the new frames,
and commit them with the reason. It runs the same command the test runs (golden_args) and records
the Taichi version and the frames' sha256 in each folder's manifest.json."""
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
# scene -> (preset, frames): the quick slab as before; each scene of assets/scenes adds its own
# small `golden` preset (a few hundred to a few thousand tets, tiny images, seconds to run)
GOLDENS = {"slab": ("quick", 3)}
GOLDENS["gold_pure"] = ("golden", 3)
GOLDENS["gold_alloy"] = ("golden", 3)
GOLDENS["slab_anisotropic"] = ("golden", 3)
GOLDENS["slab_impurities"] = ("golden", 3)
GOLDENS["steak"] = ("golden", 3)
GOLDENS["loaf"] = ("golden", 3)
GOLDENS["pizza"] = ("golden", 3)
GOLDENS["tube"] = ("golden", 4)  # twisted: its frame 2 (step 16) has torn along a helix (step 12), frame 3 shows the ends apart
GOLDENS["log_dry"] = ("golden", 2)  # its frame 1 (step 8) has split; a third frame cost a second more
GOLDENS["log_wet"] = ("golden", 2)  # frame 1 is step 16 (its golden preset: fps 12.5): split
GOLDENS["column"] = ("golden", 3)
# the slab's goldens and the test's perturbation check (tests/test_golden.py)
GOLDEN = HERE / "slab_quick"
FRAMES = GOLDENS["slab"][1]
ARGS = ["run", "slab", "--preset", "quick", "--frames", str(FRAMES), "--quiet"]


def golden_dir(scene: str) -> Path:
    return HERE / f"{scene}_{GOLDENS[scene][0]}"


def golden_args(scene: str) -> list[str]:
    preset, frames = GOLDENS[scene]
    return ["run", scene, "--preset", preset, "--frames", str(frames), "--quiet"]


def make(scene: str) -> None:
    target = golden_dir(scene)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / scene
        subprocess.run([sys.executable, "-m", "fissure.app", *golden_args(scene), "--out", str(out)], cwd=ROOT, check=True)
        target.mkdir(parents=True, exist_ok=True)
        for old in target.glob("*.png"):
            old.unlink()
        for png in sorted((out / "frames").glob("*.png")):
            shutil.copy(png, target / png.name)
    from fissure.render.compare import write_golden_manifest

    manifest = write_golden_manifest(target)
    print(f"wrote {len(manifest['files'])} golden frames to {target} (taichi {manifest['taichi']})")


def main(argv) -> int:
    sys.path.insert(0, str(ROOT))
    unknown = [s for s in argv if s not in GOLDENS]
    if unknown:
        print(f"make_golden.py: no golden entry for {', '.join(unknown)} (known: {', '.join(GOLDENS)})", file=sys.stderr)
        return 2
    for scene in argv or list(GOLDENS):
        make(scene)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
