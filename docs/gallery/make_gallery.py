"""Render one telling frame of every built-in scene's quick preset into docs/gallery/NAME.png and
a labelled contact sheet docs/gallery/contact_sheet.png (shown in the README).

    make gallery            (or .venv/bin/python docs/gallery/make_gallery.py [NAME ...])

Each scene runs its quick preset, at the tile's resolution, up to its telling frame (TELLING below; default its last frame)
into a temporary folder; only the PNGs stay. Takes the sum of the quick runs (minutes)."""
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
TELLING: dict[str, int] = {"slab": 6, "slab_impurities": 8, "steak": 4, "loaf": 6, "pizza": 4, "tube": 3, "gold_pure": 11, "gold_alloy": 12}  # scene -> frame (0-based) that shows what it is about
TILE = (640, 480)  # each scene's frame and its contact-sheet tile (width, height)


def frame_count(name: str) -> int:
    sys.path.insert(0, str(ROOT))
    from fissure.app.scene.load import load_scene

    return load_scene(name).with_overrides(preset="quick").frames


def render(name: str) -> Path:
    frame = TELLING.get(name, frame_count(name) - 1)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / name
        subprocess.run([sys.executable, "-m", "fissure.app", "run", name, "--preset", "quick", "--frames", str(frame + 1),
                        "--res", f"{TILE[0]}x{TILE[1]}", "--quiet", "--out", str(out)], cwd=ROOT, check=True)
        target = HERE / f"{name}.png"
        shutil.copy(out / "frames" / f"{frame:04d}.png", target)
    print(f"{name}: frame {frame} -> {target}")
    return target


def contact_sheet(pngs: list[Path], columns: int = 4) -> Path:
    from fissure.render.contact_sheet import contact_sheet as sheet

    target = HERE / "contact_sheet.png"
    sheet(pngs, [p.stem for p in pngs], target, tile=TILE, columns=columns)
    return target


def main(argv) -> int:
    sys.path.insert(0, str(ROOT))
    from fissure.app.scene.load import builtin_scenes

    names = argv or [name for name, _, _ in builtin_scenes()]
    for name in names:
        render(name)
    shown = [p for p in sorted(HERE.glob("*.png")) if p.stem != "contact_sheet"]
    print(f"contact sheet of {len(shown)} scenes -> {contact_sheet(shown)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
