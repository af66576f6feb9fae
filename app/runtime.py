"""The only place that calls ti.init: backend choice, threads, precision, offline kernel cache."""
from __future__ import annotations

import contextlib
import io
import os
from dataclasses import dataclass
from pathlib import Path

from fissure.app.errors import UserError

ARCHES = ("cpu", "gpu", "auto")
PRECISIONS = ("f32", "f64")


@dataclass(frozen=True)
class Runtime:
    arch: str  # the backend that actually runs: "x64", "cuda", "vulkan", ...
    requested: str
    threads: int  # CPU threads in use
    precision: str
    cache_dir: str
    requested_threads: int | None = None  # as asked (None: all cores)


_current: Runtime | None = None


def cpu_cores() -> int:
    """The cores this process may run on (its affinity, not the machine's count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def thread_count(requested: int | None) -> int:
    """The CPU threads a run uses: all cores by default, never more than there are (more threads
    than cores only make the run slower: 9,999 took 7 steps in 120 s of a 4 s run)."""
    cores = cpu_cores()
    if requested is not None and requested > cores:
        import sys

        print(f"fissure: --threads {requested}: this machine has {cores} cores; using {cores}", file=sys.stderr)
    return cores if requested is None else min(requested, cores)


def kernel_cache_dir() -> Path:
    """Stable folder for Taichi's offline cache: $FISSURE_CACHE_DIR, else the user's own
    $TI_OFFLINE_CACHE_FILE_PATH, else ~/.cache/fissure/taichi."""
    root = os.environ.get("FISSURE_CACHE_DIR") or os.environ.get("TI_OFFLINE_CACHE_FILE_PATH")
    path = Path(root) if root else Path.home() / ".cache" / "fissure" / "taichi"
    path.mkdir(parents=True, exist_ok=True)
    return path


def check_settings(arch: str, threads: int | None, precision: str) -> None:
    if arch not in ARCHES:
        raise UserError(f"--arch {arch}: expected one of {', '.join(ARCHES)}")
    if precision not in PRECISIONS:
        raise UserError(f"--precision {precision}: expected one of {', '.join(PRECISIONS)}")
    if threads is not None and threads < 1:
        raise UserError(f"--threads {threads}: expected a positive integer")


def _lighter_kernel_debug_info(ti) -> None:
    """Taichi 1.7 formats a source excerpt, wrapped to 80 columns with a caret line, for every AST
    node of every kernel it materialises, cached or not (only its compile errors show them): 4.5 of
    the 11 s of kernel loading in a short `fissure run`. Keep the file, line, function and source
    line, unwrapped. Only for the Taichi this project pins; any other keeps its own."""
    if ti.__version__ != (1, 7, 4):
        return
    try:
        from taichi.lang.ast.ast_transformer_utils import ASTTransformerContext
    except ImportError:
        return

    def get_pos_info(self, node):
        line = node.lineno + self.lineno_offset
        return f'File "{self.file}", line {line}, in {self.func.func.__name__}:\n{self.src[node.lineno - 1]}\n'

    ASTTransformerContext.get_pos_info = get_pos_info


def _memoised_kernel_sources(ti) -> None:
    """Taichi 1.7 reads a function's source again for every call of every ti.func it inlines (2,330
    times in a two-frame run): inspect scans sys.modules and tokenizes the file, then each line is
    run through textwrap. A source file does not change under a running process, and those steps
    are pure functions of it, so each is done once per function or line. The kernels built, and
    so the offline cache's keys, are the same. Only for the Taichi this project pins."""
    if ti.__version__ != (1, 7, 4):
        return
    try:
        from taichi.lang import kernel_impl
    except ImportError:
        return
    if getattr(kernel_impl, "_fissure_memoised", False):
        return
    lookup_file, lookup_lines = kernel_impl.getsourcefile, kernel_impl.getsourcelines
    files: dict = {}
    lines: dict = {}

    def getsourcefile(func):
        if func not in files:
            files[func] = lookup_file(func)
        return files[func]

    def getsourcelines(func):
        if func not in lines:
            lines[func] = lookup_lines(func)
        found, start = lines[func]
        return list(found), start

    import functools
    import textwrap
    import types

    getsourcefile.looked_up, getsourcelines.looked_up = files, lines  # (tests)
    kernel_impl.getsourcefile, kernel_impl.getsourcelines = getsourcefile, getsourcelines
    kernel_impl.textwrap = types.SimpleNamespace(fill=functools.lru_cache(maxsize=None)(textwrap.fill),
                                                 dedent=functools.lru_cache(maxsize=None)(textwrap.dedent))
    kernel_impl._fissure_memoised = True


def init_taichi(arch: str = "cpu", threads: int | None = None, precision: str = "f32") -> Runtime:
    """Initialise Taichi once per process. `auto` takes CUDA or Vulkan when present, else the CPU;
    `gpu` insists on one. A second call with the same settings is a no-op; with other settings it
    is an error, because kernels and fields are already bound to the first (threads=None asks for
    no particular count: it takes the first call's)."""
    global _current
    check_settings(arch, threads, precision)
    if _current is not None:
        wanted_threads = _current.requested_threads if threads is None else threads
        if (_current.requested, _current.requested_threads, _current.precision) != (arch, wanted_threads, precision):
            raise RuntimeError(f"Taichi already initialised as {_current}; cannot re-init as {arch}/{precision}")
        return _current

    import taichi as ti

    _lighter_kernel_debug_info(ti)
    _memoised_kernel_sources(ti)
    cache = kernel_cache_dir()
    kwargs = dict(
        default_fp=ti.f64 if precision == "f64" else ti.f32,
        default_ip=ti.i32,
        offline_cache=True,
        random_seed=0,
        # fast-math lets LLVM reassociate sums; that breaks bit-identical results between builds
        fast_math=False,
        # Taichi's own IR optimiser: measured, it is 70-80 % of a kernel's compile time and buys
        # nothing LLVM's optimiser does not (the same s/frame; some float operations round
        # differently, docs/benchmarks.md)
        advanced_optimization=False,
        log_level=ti.ERROR,
    )
    if os.environ.get("FISSURE_CACHE_DIR") or not os.environ.get("TI_OFFLINE_CACHE_FILE_PATH"):
        kwargs["offline_cache_file_path"] = str(cache)  # (Taichi warns when it overrides the user's variable)
    used = thread_count(threads)
    if threads is not None:
        kwargs["cpu_max_num_threads"] = used
    with contextlib.redirect_stdout(io.StringIO()):  # ti.init prints "Starting on arch=..." to stdout
        if arch == "cpu":
            ti.init(arch=ti.cpu, **kwargs)
        else:
            try:
                ti.init(arch=[ti.cuda, ti.vulkan], enable_fallback=(arch == "auto"), **kwargs)
            except RuntimeError:
                raise UserError("--arch gpu: no CUDA or Vulkan device on this machine (use --arch cpu or auto)") from None
    chosen = str(ti.lang.impl.current_cfg().arch).split(".")[-1]
    _current = Runtime(arch=chosen, requested=arch, threads=used, precision=precision, cache_dir=str(cache),
                       requested_threads=threads)
    return _current


def current() -> Runtime | None:
    return _current
