"""checkpoint.npz: what `fissure run --resume` continues from. One file, written atomically after
a frame: the World's state (sim.world.checkpoint), the summary so far, and a fingerprint of everything
that decides the result (the scene with the contents of the files it names, the overrides, the
code, Taichi, arch and precision), so a resumed run is bit for bit the run that was never
interrupted, and a resume against anything else is refused."""
from __future__ import annotations

import hashlib
import json
import math
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fissure.app.errors import UserError
from fissure.app.paths import repo_root
from fissure.render.atomic import atomic_path

META = "__meta__"
# the share of a run that writing checkpoints may take before they are written less often
AUTO_BUDGET = 0.05
# what may differ between the run and its resume: how long it is and how often it checkpoints
FREE_KEYS = ("frames", "checkpoint_every")


@dataclass
class Checkpoint:
    frame: int  # the last frame written before it
    fingerprint: str
    summary: dict
    timings: dict  # sim_s, render_s, wall_s so far
    state: dict  # sim.world.checkpoint.world_state


def fingerprint(spec, runtime) -> str:
    """sha256 of what decides a run's frames and fragments (module docstring)."""
    import taichi as ti

    scene = spec.to_dict(path=_file_digest)
    for key in FREE_KEYS:
        scene.pop(key, None)
    record = {"scene": scene, "code": _code_digest(), "taichi": list(ti.__version__), "arch": runtime.arch,
              "precision": runtime.precision}
    return hashlib.sha256(json.dumps(record, sort_keys=True, default=str).encode()).hexdigest()


def save(path: Path, frame: int, world, summary: dict, timings: dict, key: str) -> None:
    """Write the checkpoint after frame `frame` (atomically: a kill leaves the previous one)."""
    from fissure.sim.world.checkpoint import world_state

    meta = {"frame": frame, "fingerprint": key, "summary": summary, "timings": timings}
    arrays = world_state(world)
    arrays[META] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with atomic_path(path) as tmp:
        np.savez(tmp, **arrays)


def load(path: Path) -> Checkpoint:
    """The checkpoint at `path`; one line (UserError) if it cannot be read."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
        meta = json.loads(arrays.pop(META).tobytes())
        return Checkpoint(int(meta["frame"]), meta["fingerprint"], meta["summary"], meta["timings"], arrays)
    except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile) as err:  # (cut short: BadZipFile)
        raise UserError(f"--resume: {path}: not a readable checkpoint ({err}); --force starts the run over") from None


class Schedule:
    """When to write a checkpoint: every `every` frames (0: never), or with `every` None after
    each frame as long as that takes under AUTO_BUDGET of the frames' time, else as often as
    stays within it (measured from the second write on: the first compiles its kernels). Never
    after frame 0: the rest state is no work to redo."""

    def __init__(self, every: int | None):
        self.every = every
        self.interval = every or 1
        self.since = 0
        self.writes = 0

    def due(self, frame: int) -> bool:
        """Counts frame `frame`; whether a checkpoint follows it."""
        if frame == 0:
            return False
        self.since += 1
        return self.every != 0 and self.since >= self.interval

    def write(self, frame_seconds: float, *save_args) -> None:
        """save(*save_args), timed to set the interval of the automatic schedule."""
        t0 = time.perf_counter()
        save(*save_args)
        seconds = time.perf_counter() - t0
        self.since = 0
        self.writes += 1
        if self.every is None and self.writes > 1 and frame_seconds > 0:
            self.interval = max(1, math.ceil(seconds / (AUTO_BUDGET * frame_seconds)))


def _file_digest(path: Path) -> str:
    """A path in the scene by what it holds: its bytes, or a folder's files (slice stacks)."""
    path = Path(path)
    h = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for f in files:
        h.update(f.name.encode())
        try:
            h.update(f.read_bytes())
        except OSError:
            h.update(b"(missing)")
    return h.hexdigest()


_CODE_DIGEST: str | None = None


def _code_digest() -> str:
    """sha256 of fissure's own source (app, sim, render): another version may step differently."""
    global _CODE_DIGEST
    if _CODE_DIGEST is None:
        root = repo_root()
        h = hashlib.sha256()
        for package in ("app", "sim", "render"):
            for f in sorted((root / package).rglob("*.py")):
                h.update(str(f.relative_to(root)).encode())
                h.update(f.read_bytes())
        _CODE_DIGEST = h.hexdigest()
    return _CODE_DIGEST
