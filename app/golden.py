"""Golden tests of a user's own scene (docs/pipeline.md#your-own-golden-tests): `make` runs the
scene and keeps chosen frames with the recipe that made them; `check` runs the recipe again and
compares the frames by the rule of render.compare (bit for bit under the same Taichi version on
the CPU, else the tolerance rule). The folder:

    golden.json      the recipe: scene, preset, frames, overrides, seed, size, precision, and the
                     sha256 of the scene file (a scene changed since is said, not compared)
    manifest.json    the Taichi version and each PNG's sha256 (render.compare)
    NNNN.png         the kept frames"""
from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

from fissure.app.errors import GoldenMismatch, UserError

__all__ = ["GoldenMismatch", "Recipe", "Report", "assert_golden", "check", "make"]

RECIPE = "golden.json"
_KEEP = re.compile(r"\s*\d+\s*(,\s*\d+\s*)*")


@dataclass(frozen=True)
class Recipe:
    scene: str  # a built-in scene's name, or the file's path relative to the golden folder
    scene_sha256: str
    frames: int
    keep: list  # the frames stored
    preset: str = ""
    settings: list = field(default_factory=list)
    seed: int = 0
    res: list = field(default_factory=list)
    precision: str = "f32"
    arch: str = "x64"  # the backend that made the frames (another one is compared by tolerance)


@dataclass(frozen=True)
class FrameCheck:
    frame: int
    passed: bool
    reason: str


@dataclass(frozen=True)
class Report:
    folder: Path
    frames: list  # FrameCheck per kept frame

    @property
    def passed(self) -> bool:
        return all(f.passed for f in self.frames)

    def lines(self) -> list[str]:
        return [f"frame {f.frame}: {'ok' if f.passed else 'FAILED'}: {f.reason}" for f in self.frames]


def parse_keep(text: str | None, frames: int) -> list[int]:
    """`--keep 0,8,16` -> [0, 8, 16] (None: every frame); one line if a frame is not in the run."""
    if text is None:
        return list(range(frames))
    if not _KEEP.fullmatch(str(text)):
        raise UserError(f"--keep {text}: expected frame numbers separated by commas, e.g. 0,8,16")
    keep = sorted({int(k) for k in str(text).split(",")})
    if keep[-1] >= frames:
        raise UserError(f"--keep {text}: the run has frames 0..{frames - 1}")
    return keep


def make(scene, folder, *, keep: str | None = None, force: bool = False, threads=None, quiet: bool = True,
         precision: str = "f32", **load_options) -> Recipe:
    """Run `scene` (a built-in name or a .toml file; `load_options` as fissure.load's) on the CPU
    and keep its frames `keep` in `folder` with their recipe; an earlier golden there needs
    `force`."""
    from fissure.app import api
    from fissure.render.compare import write_golden_manifest

    folder = Path(folder)
    if isinstance(scene, dict) or not isinstance(scene, (str, os.PathLike)):
        raise UserError("golden: the scene must be a built-in scene's name or a .toml file (a golden test runs "
                        "it again from there)")
    if (folder / RECIPE).exists() and not force:
        raise UserError(f"--out {folder}: holds a golden test already; --force replaces it")
    if folder.exists() and not folder.is_dir():
        raise UserError(f"--out {folder}: is a file, expected a folder")
    loaded = api.load(scene, **load_options)
    kept = parse_keep(keep, loaded.frames)
    with tempfile.TemporaryDirectory(prefix="fissure-golden-") as tmp:
        run = api.run(loaded, Path(tmp) / "run", arch="cpu", threads=threads, precision=precision, quiet=quiet)
        recipe = Recipe(scene=_scene_reference(scene, loaded, folder), scene_sha256=_sha256(loaded.spec.source),
                        frames=loaded.frames, keep=kept, preset=loaded.preset, settings=list(loaded.settings),
                        seed=loaded.seed, res=list(loaded.spec.render.res), precision=precision,
                        arch=run.summary["arch"])
        staged = folder.parent / f".{folder.name}.part{os.getpid()}"
        shutil.rmtree(staged, ignore_errors=True)
        staged.mkdir(parents=True)
        for k in kept:
            shutil.copy(run.frames[k], staged / run.frames[k].name)
    write_golden_manifest(staged)
    (staged / RECIPE).write_text(json.dumps(asdict(recipe), indent=2) + "\n")
    if folder.exists():
        shutil.rmtree(folder)
    os.replace(staged, folder)
    return recipe


def check(folder, *, diff_dir=None, threads=None, quiet: bool = True) -> Report:
    """Run the recipe in `folder` again and compare its kept frames (render.compare.check_golden);
    the differences of failed frames go to `diff_dir` (default: a temporary folder, said in the
    reasons)."""
    from fissure.app import api
    from fissure.app.scene.load import resolve_scene_path
    from fissure.render.compare import check_golden

    folder = Path(folder)
    recipe = read_recipe(folder)
    scene = _scene_path(recipe, folder)
    found = _sha256(resolve_scene_path(scene))
    if found != recipe.scene_sha256:
        return Report(folder, [FrameCheck(k, False, f"{scene} has changed since the golden was made; "
                                                    f"`fissure golden make ... --force` makes it again")
                               for k in recipe.keep])
    loaded = api.load(scene, preset=recipe.preset, set=recipe.settings, frames=recipe.frames, seed=recipe.seed,
                      res=tuple(recipe.res) if recipe.res else None)
    diff_dir = Path(diff_dir) if diff_dir is not None else Path(tempfile.mkdtemp(prefix="fissure-golden-diff-"))
    with tempfile.TemporaryDirectory(prefix="fissure-golden-") as tmp:
        run = api.run(loaded, Path(tmp) / "run", arch="cpu", threads=threads, precision=recipe.precision, quiet=quiet)
        results = []
        for k in recipe.keep:
            name = f"{k:04d}.png"
            result = check_golden(run.frames[k], folder, name, diff_dir, exact=run.summary["arch"] == recipe.arch)
            results.append(FrameCheck(k, result.passed, result.reason.replace(str(run.frames[k]), f"frame {k}")))
    return Report(folder, results)


def assert_golden(folder, **options) -> Report:
    """For a pytest test: `fissure.golden.assert_golden("tests/golden/my_scene")` fails with one
    line per frame that differs."""
    report = check(folder, **options)
    assert report.passed, "\n".join([f"golden test {folder} failed:"] + report.lines())
    return report


def read_recipe(folder: Path) -> Recipe:
    path = Path(folder) / RECIPE
    try:
        raw = json.loads(path.read_text())
        return Recipe(**raw)
    except FileNotFoundError:
        raise UserError(f"{folder}: not a golden test folder (no {RECIPE}; `fissure golden make` writes one)") from None
    except (OSError, ValueError, TypeError) as err:
        raise UserError(f"{path}: not a golden recipe ({err})") from None


def _scene_reference(arg, loaded, folder: Path) -> str:
    """How the recipe names the scene: a built-in's name as given, a file by its path from the
    golden folder (both may move together, as in a repository)."""
    text = os.fspath(arg)
    if Path(text).name == text and not text.endswith(".toml") and not Path(text).is_file():
        return text
    return Path(os.path.relpath(loaded.spec.source, folder.resolve())).as_posix()


def _scene_path(recipe: Recipe, folder: Path) -> str:
    if "/" not in recipe.scene and not recipe.scene.endswith(".toml"):
        return recipe.scene
    return str((folder / recipe.scene).resolve())


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
