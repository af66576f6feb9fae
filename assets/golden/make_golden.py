"""Regenerate the golden frames of the quick slab (tests/test_golden.py compares against them).

    .venv/bin/python assets/golden/make_golden.py

Run it only after a deliberate change to the simulation or the renderer, look at the new frames,
and commit them with the reason. It runs the same command the test runs and records the Taichi
version and the frames' sha256 in manifest.json."""
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
GOLDEN = HERE / "slab_quick"
FRAMES = 3
ARGS = ["run", "slab", "--preset", "quick", "--frames", str(FRAMES), "--quiet"]


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "slab"
        subprocess.run([sys.executable, "-m", "app", *ARGS, "--out", str(out)], cwd=ROOT, check=True)
        GOLDEN.mkdir(parents=True, exist_ok=True)
        for old in GOLDEN.glob("*.png"):
            old.unlink()
        for png in sorted((out / "frames").glob("*.png")):
            shutil.copy(png, GOLDEN / png.name)
    sys.path.insert(0, str(ROOT))
    from render.compare import write_golden_manifest

    manifest = write_golden_manifest(GOLDEN)
    print(f"wrote {len(manifest['files'])} golden frames to {GOLDEN} (taichi {manifest['taichi']})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
