"""The output folder of a run: what counts as an earlier run there, where this run writes, and how
a finished rerun takes the earlier one's place. A run never deletes what it did not write:

- into a folder without a run it writes directly;
- into a folder with one it needs --force (or --resume), and then writes into the hidden staging
  folder OUT/.fissure-next, so the earlier run stays whole until the new one is complete; only
  then are the earlier run's files (the numbered frames/fragments/colliders/tets files of the frames its
  summary counts, summary.json, curves.csv, video.mp4, render.json, checkpoint.npz) replaced by the new ones. Other files
  in the folder are never touched. A failed or interrupted rerun leaves the earlier run as it was
  (and its own frames in the staging folder, for --resume);
- temporary files of a killed run (`.NNNN.partPID.png` ...) are removed by the next run;
- one run at a time per folder: a run holds an OS lock on OUT/.fissure-lock from before it reads
  the folder until it ends (the kernel drops it when the process dies, so a killed run never
  blocks the next), and a second run into a locked folder is refused in one line naming the
  holder's pid."""
from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

try:
    import fcntl
except ImportError:  # (not POSIX: no lock)
    fcntl = None

from fissure.app.errors import NothingToDo, UserError
from fissure.app.paths import unusable_name

STAGING = ".fissure-next"
LOCK = ".fissure-lock"
SUMMARY = "summary.json"
CURVES = "curves.csv"
VIDEO = "video.mp4"
RENDER_JSON = "render.json"
CHECKPOINT = "checkpoint.npz"
OUTPUT_FOLDERS = (("frames", ".png"), ("fragments", ".ply"), ("colliders", ".ply"), ("tets", ".vtu"))
RUN_FILES = (SUMMARY, CURVES, VIDEO, RENDER_JSON, CHECKPOINT)
# the temporary names render.atomic writes under: a run killed mid-write leaves one behind
_STALE_PART = re.compile(r"\.(\d{4,}|summary|curves|video|render|checkpoint)\.part\d+\.(png|ply|vtu|json|csv|mp4|npz)")


def numbered(folder: Path, suffix: str) -> list[Path]:
    """The per-frame files NNNN<suffix> of a folder (four digits or more: frame 10000 too), in
    frame order."""
    files = [p for p in folder.glob(f"*{suffix}") if len(p.stem) >= 4 and p.stem.isdigit()]
    return sorted(files, key=lambda p: int(p.stem))


def numbered_below(folder: Path, suffix: str, frames: int | None) -> list[Path]:
    """numbered(folder, suffix) of the frames below `frames` (all if None)."""
    return [p for p in numbered(folder, suffix) if frames is None or int(p.stem) < frames]


def run_files(folder: Path, frames: int | None = None) -> list[Path]:
    """The files of a run in `folder`: numbered frame files (below `frames` if given) and the run's
    records."""
    files = [p for name, suffix in OUTPUT_FOLDERS for p in numbered_below(folder / name, suffix, frames)]
    return files + [folder / name for name in RUN_FILES if (folder / name).is_file()]


def _frames_of_run(folder: Path) -> int | None:
    """How many frames the run in `folder` was to write (its summary says), None if unknown."""
    frames = _summary(folder).get("frames")
    return frames if isinstance(frames, int) and not isinstance(frames, bool) and frames >= 0 else None


@dataclass(frozen=True)
class Target:
    """Where a run writes (`work`) for the folder the user named (`out`)."""

    out: Path
    work: Path
    resume_from: Path | None = None  # the checkpoint to continue from

    @property
    def staged(self) -> bool:
        return self.work != self.out


def _summary(folder: Path) -> dict:
    try:
        summary = json.loads((folder / SUMMARY).read_text())
        return summary if isinstance(summary, dict) else {}
    except (OSError, ValueError):
        return {}


def _status(folder: Path) -> str | None:
    return _summary(folder).get("status")


def describe_run(folder: Path) -> str:
    """A few words on the run in `folder` for an error line: its status and frames."""
    summary = _summary(folder)
    frames = len(numbered_below(folder / "frames", ".png", _frames_of_run(folder)))
    if {"status", "scene"} <= summary.keys():
        return f"a {summary['status']} run of {summary['scene']} ({frames} frames)"
    return f"a run's files ({frames} frames)" if frames else "a run's files"


def plan(out: Path, force: bool, resume: bool) -> Target:
    """Where this run writes, by the rules of the module docstring; one line (UserError) when the
    folder holds a run and neither --force nor --resume was given. `resume` and `force` together:
    continue if there is a checkpoint, else start over. Called under folder_lock(out), which has
    checked that the folder can be written."""
    staging = out / STAGING
    if _status(staging) == "complete" and not (staging / CHECKPOINT).exists():
        replace_earlier_run(Target(out, staging))  # a rerun stopped between finishing and moving in
    if resume:
        for folder in (staging, out):
            if (folder / CHECKPOINT).is_file():
                return Target(out, folder, folder / CHECKPOINT)
    if not run_files(out):
        return Target(out, out)
    if resume and not force:
        if _status(out) == "complete":
            raise NothingToDo(f"{out}: {describe_run(out)}; nothing to resume")
        raise UserError(f"--resume: {out} holds {describe_run(out)} and no {CHECKPOINT} to continue from "
                        f"(--force starts it over)")
    if not force:
        raise UserError(f"--out {out} holds {describe_run(out)}; --force replaces it once the new run is "
                        f"complete, --resume continues it, or choose another --out")
    return Target(out, staging)


def prepare(target: Target) -> None:
    """Make the folder this run writes into: a fresh staging folder (it is ours alone) or the
    output folder, cleared of a killed run's temporary files."""
    if target.staged and target.resume_from is None and target.work.exists():
        shutil.rmtree(target.work)
    target.work.mkdir(parents=True, exist_ok=True)
    remove_stale_parts(target.out)
    if target.staged:
        remove_stale_parts(target.work)


def remove_stale_parts(folder: Path) -> None:
    for sub in (folder, *(folder / f for f, _ in OUTPUT_FOLDERS)):
        for stale in sub.glob(".*.part*"):
            if _STALE_PART.fullmatch(stale.name):
                stale.unlink()


def replace_earlier_run(target: Target) -> None:
    """A complete staged run takes the earlier run's place: the earlier run's files go (the frames
    its summary counts; every numbered file if it has none), the new ones are moved in (renames
    within one file system), summary.json last."""
    for old in run_files(target.out, _frames_of_run(target.out)):
        old.unlink()
    new = run_files(target.work)
    for path in sorted(new, key=lambda p: p.name == SUMMARY):
        dest = target.out / path.relative_to(target.work)
        dest.parent.mkdir(exist_ok=True)
        os.replace(path, dest)
    shutil.rmtree(target.work)


def check_output_folder(out: Path) -> None:
    """One line (UserError) if the run could not write into `out`: a file in the way, a
    read-only folder; checked before anything is computed or written."""
    why = unusable_name(out)
    if why:
        raise UserError(f"--out {str(out)!r}: not a usable folder name ({why})")
    for parent in [out, *out.parents]:
        if parent.exists():
            if not parent.is_dir():
                raise UserError(f"--out {out}: {parent} is a file, expected a folder")
            if not os.access(parent, os.W_OK | os.X_OK):
                raise UserError(f"--out {out}: {parent} is not writable")
            break
    for folder, _suffix in OUTPUT_FOLDERS:
        sub = out / folder
        if sub.exists() and (not sub.is_dir() or not os.access(sub, os.W_OK | os.X_OK)):
            raise UserError(f"--out {out}: {sub} is {'not a folder' if not sub.is_dir() else 'not writable'}")


@contextlib.contextmanager
def folder_lock(out: Path, name: str | None = None):
    """Hold OUT's run lock while the block runs (module docstring); one line (UserError), starting
    with `name` (default: `--out OUT`), if another run holds it or the folder cannot be made. A
    folder made only to hold the lock is removed again if the run wrote nothing into it."""
    name = name or f"--out {out}"
    check_output_folder(out)
    made = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserError(f"{name}: cannot write there ({err.strerror or err})") from None
    fd = _acquire(out, name)
    try:
        yield
    finally:
        with contextlib.suppress(OSError):  # (the folder gone meanwhile: nothing to tidy)
            if made and [p.name for p in out.iterdir()] == [LOCK]:
                (out / LOCK).unlink()
                out.rmdir()
        os.close(fd)


def _acquire(out: Path, name: str) -> int:
    """The open, locked OUT/.fissure-lock with this process's pid in it."""
    path = out / LOCK
    for _attempt in range(3):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as err:
            raise UserError(f"{name}: cannot write there ({err.strerror or err})") from None
        if fcntl is None:
            return fd
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise UserError(f"{name}: another fissure run is writing there (pid {holder}); wait for it "
                            f"to end or choose another folder") from None
        try:  # the file may have been removed by a run that just ended: lock the one at the path
            current = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            current = False
        if current:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            return fd
        os.close(fd)
    raise UserError(f"{name}: could not lock {path} (other runs keep making and removing it)")
