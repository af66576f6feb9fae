"""Which sets of kernels the kernel cache already holds, so that the progress line says "compiling
kernels" only when they are being compiled: Taichi loads or compiles a kernel at its first launch
and does not say which. A set is the tet law's terms and the node and stencil terms a World's
kernels are built for (sim.world.pool), with what else Taichi's cache key holds (precision, arch,
threads, Taichi's version) and the kernels' source. A run that completes its first frame adds its
set to `fissure-kernel-sets.txt` in the cache folder; Taichi writes the kernels there when the
process exits."""
from __future__ import annotations

import hashlib
from pathlib import Path

from fissure.app.paths import source_digest
from fissure.render.atomic import write_text

RECORD = "fissure-kernel-sets.txt"
KERNEL_SOURCES = ("sim", "render")


def kernel_set(world, runtime) -> str:
    """The key of the kernels `world` runs under `runtime` (app.runtime.Runtime)."""
    import taichi as ti

    device = world.device
    text = "|".join([",".join(device.law.names), ",".join(device.terms), runtime.precision, runtime.arch,
                     str(runtime.threads), ".".join(map(str, ti.__version__)), source_digest(KERNEL_SOURCES)])
    return hashlib.sha256(text.encode()).hexdigest()


def _known(cache_dir: str) -> set[str]:
    try:
        return set((Path(cache_dir) / RECORD).read_text().split())
    except OSError:
        return set()


def compiled(cache_dir: str, key: str) -> bool:
    return key in _known(cache_dir)


def record(cache_dir: str, key: str) -> None:
    """Add `key` to the cache folder's record (atomically; a folder that cannot be written to only
    means the note may show again)."""
    known = _known(cache_dir)
    if key in known:
        return
    try:
        write_text(Path(cache_dir) / RECORD, "\n".join(sorted(known | {key})) + "\n")
    except OSError:
        pass
