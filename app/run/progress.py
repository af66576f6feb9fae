"""Progress on stderr: a redrawn bar on a terminal, a line every ~10% otherwise."""
from __future__ import annotations

import sys
import time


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

    def update(self, done: int, note: str = "") -> None:
        self.done = done
        if self.quiet:
            return
        elapsed = time.perf_counter() - self.start
        eta = elapsed / done * (self.total - done) if done else float("nan")
        frac = done / self.total
        if self._tty:
            bar = "#" * int(28 * frac)
            self.stream.write(f"\r{self.label} [{bar:<28}] {done}/{self.total} {elapsed:6.1f}s eta {eta:5.0f}s {note}  ")
            if done >= self.total:
                self.stream.write("\n")
            self.stream.flush()
            return
        decile = int(10 * frac)
        if decile != self._last_decile or done >= self.total:
            self._last_decile = decile
            self.stream.write(f"{self.label}: {done}/{self.total} ({100 * frac:3.0f}%) {elapsed:.1f}s {note}\n")
            self.stream.flush()

    def message(self, text: str) -> None:
        if not self.quiet:
            if self._tty:
                self.stream.write("\n")
            self.stream.write(text + "\n")
            self.stream.flush()


LONG_RUN_S = 3600.0
MEASURED_FRAMES = 2  # simulated frames the rate is measured over (the first includes kernel compiles)


def long_run_warning(sim_frame_seconds: list[float], frames_left: int) -> str | None:
    """A one-line warning when the frames left would take more than an hour at the rate of the
    simulated frames so far (None before MEASURED_FRAMES of them, or when it is quicker)."""
    if len(sim_frame_seconds) < MEASURED_FRAMES:
        return None
    rate = min(sim_frame_seconds[-MEASURED_FRAMES:])  # the faster: compiles and noise only slow a frame
    left = rate * frames_left
    if left <= LONG_RUN_S:
        return None
    return (f"fissure: warning: at {rate:.3g} s a frame the {frames_left} frames left take about "
            f"{left / 3600:.2g} h (Ctrl-C stops it and keeps what is written)")
