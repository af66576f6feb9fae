"""Progress on stderr: a redrawn bar on a terminal, a line every ~10% otherwise; inside a frame
that runs longer than a few seconds, its steps (step k of n, Newton and CG iterations so far), and
a line while the first step compiles the kernels."""
from __future__ import annotations

import contextlib
import sys
import threading
import time

STEPS_AFTER_S = 2.0  # a frame shows its steps once it has run this long
STEP_LINE_EVERY_S = 5.0  # off a terminal, at most one step line this often
COMPILE_NOTE_AFTER_S = 2.0  # a first step still running after this is compiling kernels
CLEAR_LINE = "\x1b[K"  # (a terminal's: the rest of a redrawn line)


class Progress:
    def __init__(self, total: int, label: str, quiet: bool = False, stream=None):
        self.total = max(int(total), 1)
        self.label = label
        self.quiet = quiet
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self.done = 0
        self._last_decile = -1
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_step_line = float("-inf")  # when a log last got a step line

    def update(self, done: int, note: str = "") -> None:
        self.done = done
        if self.quiet:
            return
        elapsed = time.perf_counter() - self.start
        eta = elapsed / done * (self.total - done) if done else float("nan")
        frac = done / self.total
        if self._tty:
            bar = "#" * int(28 * frac)
            self.stream.write(f"\r{self.label} [{bar:<28}] {done}/{self.total} {elapsed:6.1f}s eta {eta:5.0f}s {note}"
                              f"{CLEAR_LINE}")
            if done >= self.total:
                self.stream.write("\n")
            self.stream.flush()
            return
        decile = int(10 * frac)
        if decile != self._last_decile or done >= self.total:
            self._last_decile = decile
            self.stream.write(f"{self.label}: {done}/{self.total} ({100 * frac:3.0f}%) {elapsed:.1f}s {note}\n")
            self.stream.flush()

    def step(self, frame: int, k: int, n: int, newton: int, cg: int, frame_start: float) -> None:
        """After step k of the n of `frame` (its Newton and CG iterations so far): shown once the
        frame has run STEPS_AFTER_S, redrawn on a terminal, a line every STEP_LINE_EVERY_S
        otherwise."""
        now = time.perf_counter()
        if self.quiet or now - frame_start < STEPS_AFTER_S:
            return
        text = (f"{self.label}: frame {frame} step {k}/{n}, {newton} Newton / {cg} CG iterations, "
                f"{now - frame_start:.1f}s")
        if self._tty:
            self.stream.write(f"\r{text}{CLEAR_LINE}")
        elif now - self._last_step_line >= STEP_LINE_EVERY_S:
            self._last_step_line = now
            self.stream.write(text + "\n")
        else:
            return
        self.stream.flush()

    @contextlib.contextmanager
    def compiling(self, cache_dir: str):
        """Around a run's first step: if it is still running after COMPILE_NOTE_AFTER_S, say that it
        is compiling the kernels (Taichi compiles them at their first launch, once per set of terms,
        then loads them from the cache)."""
        note = threading.Timer(COMPILE_NOTE_AFTER_S, self.message,
                               (f"{self.label}: compiling kernels for this set of materials and contacts "
                                f"(once: later runs load them from {cache_dir})...",))
        note.daemon = True
        if not self.quiet:
            note.start()
        try:
            yield
        finally:
            note.cancel()

    def message(self, text: str) -> None:
        if not self.quiet:
            if self._tty:
                self.stream.write("\n")
            self.stream.write(text + "\n")
            self.stream.flush()


LONG_RUN_S = 3600.0
MEASURED_FRAMES = 2  # simulated frames the rate is measured over (the first includes kernel compiles)
MEASURED_STEPS = 3  # steps the rate is measured over (after the run's first, which compiles)


def long_run_warning(sim_frame_seconds: list[float], frames_left: int) -> str | None:
    """A one-line warning when the frames left would take more than an hour at the rate of the
    simulated frames so far (None before MEASURED_FRAMES of them, or when it is quicker)."""
    if len(sim_frame_seconds) < MEASURED_FRAMES:
        return None
    rate = min(sim_frame_seconds[-MEASURED_FRAMES:])  # the faster: compiles and noise only slow a frame
    return _long_run_text(rate, "frame", frames_left)


def _long_run_text(rate: float, unit: str, left_count: int) -> str | None:
    left = rate * left_count
    if left <= LONG_RUN_S:
        return None
    return (f"fissure: warning: at {rate:.3g} s a {unit} the {left_count:,} {unit}s left take about "
            f"{left / 3600:.2g} h (Ctrl-C stops it and keeps what is written)")


class LongRunWatch:
    """Warns once that the rest of the run would take more than an hour: from the steps measured
    so far (a run whose every step is slow says so within its first frame, not after two), or
    from its frames (long_run_warning)."""

    def __init__(self):
        self.warned = False
        self.step_seconds: list[float] = []

    def step(self, seconds: float, steps_left: int) -> str | None:
        """After a step that compiled nothing: its seconds and the steps of the run still to go."""
        self.step_seconds.append(seconds)
        if self.warned or len(self.step_seconds) < MEASURED_STEPS:
            return None
        return self._once(_long_run_text(min(self.step_seconds[-MEASURED_STEPS:]), "step", steps_left))

    def frame(self, sim_frame_seconds: list[float], frames_left: int) -> str | None:
        return None if self.warned else self._once(long_run_warning(sim_frame_seconds, frames_left))

    def _once(self, warning: str | None) -> str | None:
        self.warned = self.warned or warning is not None
        return warning
