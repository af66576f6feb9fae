"""`fissure export`: a run folder's fragment files into another format. Each format is a module
of this package with `outputs(run)` (the names it writes) and `write(run, stage, each_frame)`;
USD writes one file, the others a file per frame in a folder.

Nothing is half written: the export goes into a hidden staging folder beside its output and is
moved into place only when every file is done, and an output that exists already is refused
without `force` (with it, the files of the same names are replaced and nothing else is touched)."""
from __future__ import annotations

import importlib
import os
import shutil
from pathlib import Path

from fissure.app.errors import UserError
from fissure.app.export.run_folder import open_run

FORMATS = ("obj", "glb", "vtu", "usd")
USD_SUFFIXES = (".usd", ".usda", ".usdc")
EXPORTS = "exports"  # the folder in the run folder that takes the exports by default


def default_out(run_dir: Path, fmt: str) -> Path:
    run_dir = Path(run_dir)
    return run_dir / EXPORTS / ("fragments.usdc" if fmt == "usd" else fmt)


def format_module(fmt: str):
    """The module that writes `fmt`; a one-line error when it needs what is not installed."""
    if fmt not in FORMATS:
        raise UserError(f"--format {fmt}: unknown format, expected one of {', '.join(FORMATS)}")
    if fmt == "usd":
        try:
            import pxr  # noqa: F401
        except ImportError:
            raise UserError("--format usd needs the USD library (pxr), which is not installed: "
                            "pip install 'fissure[usd]' (usd-core)") from None
    return importlib.import_module(f"fissure.app.export.{fmt}")


def export_run(run_dir, fmt: str, frames: str | None = None, out=None, force: bool = False,
               progress=None) -> Path:
    """Export the run in `run_dir` (the frames `frames` selects, app.export.run_folder) to `out`
    (default_out); `progress(done, total)` after each frame. Returns the output path."""
    if fmt not in FORMATS:
        raise UserError(f"--format {fmt}: unknown format, expected one of {', '.join(FORMATS)}")
    run = open_run(run_dir, frames)
    out = Path(out) if out is not None else default_out(run.path, fmt)
    if fmt == "usd":  # (a bad name is said before a missing library)
        _check_out(out, fmt, out.parent, [out.name], force)
    module = format_module(fmt)
    names = [out.name] if fmt == "usd" else module.outputs(run)
    folder = out.parent if fmt == "usd" else out
    _check_out(out, fmt, folder, names, force)
    base = folder.parent  # the staging folder goes in the nearest folder there is (and nothing is made before)
    while not base.exists() and base != base.parent:
        base = base.parent
    stage = base / f".{folder.name}.part{os.getpid()}"
    done = [0]

    def each_frame():
        done[0] += 1
        if progress is not None:
            progress(done[0], len(run.files))

    try:
        stage.mkdir()
        if fmt == "usd":
            module.write(run, stage / out.name, each_frame)
        else:
            module.write(run, stage, each_frame)
        folder.mkdir(parents=True, exist_ok=True)
        for name in names:
            os.replace(stage / name, folder / name)
    except OSError as err:
        raise UserError(f"--out {out}: cannot write there ({err.strerror or err})") from None
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return out


def _check_out(out: Path, fmt: str, folder: Path, names: list[str], force: bool) -> None:
    if fmt == "usd":
        if out.suffix not in USD_SUFFIXES:
            raise UserError(f"--out {out}: a USD export is one file, expected a name ending in "
                            f"{', '.join(USD_SUFFIXES)}")
        if out.is_dir():
            raise UserError(f"--out {out}: is a folder, expected a USD file name")
    elif out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: is a file, expected a folder (a {fmt.upper()} export is a file per frame)")
    there = [folder / name for name in names if (folder / name).exists()]
    if there and not force:
        raise UserError(f"--out {out}: holds an earlier export ({there[0]}); --force replaces its files")
