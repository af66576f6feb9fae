"""Where a run's time goes: wall seconds per phase of the simulation (assembly, PCG, coarse
set-up, fracture, topology, ...), for the per-phase breakdown a run reports (docs/cli.md, summary.json's `phases_s`).

Phases are exclusive: one started inside another pauses it, so the phases of a frame add up to
its time. The device is synchronised at every phase boundary (a GPU runs kernels
asynchronously: without it a kernel's time would land in whichever phase next waits for it);
on the CPU kernels finish before their launch returns and the sync costs nothing. A *span*
(`span`) is inclusive and overlaps phases: the redistribution rounds are a span over the
assembly, PCG and topology work they do.

    from fissure.sim.phases import clock
    clock.start("assembly"); ...; clock.stop()
    with clock.phase("topology"): ...
    before = clock.totals(); ...; clock.since(before)   # {"assembly": s, ..., "spans": {...}}"""
from __future__ import annotations

import contextlib
import sys
import time

SPANS = "spans"


class PhaseClock:
    def __init__(self, timer=time.perf_counter):
        self.seconds: dict[str, float] = {}
        self.span_seconds: dict[str, float] = {}
        self._timer = timer
        self._stack: list[str] = []
        self._mark = timer()

    def _charge(self, now: float) -> None:
        if self._stack:
            name = self._stack[-1]
            self.seconds[name] = self.seconds.get(name, 0.0) + (now - self._mark)
        self._mark = now

    def start(self, name: str, sync: bool = True) -> None:
        """Enter phase `name` (pausing the one it is inside). `sync=False` for host work that
        follows a read from the device (which has waited for it already)."""
        if sync:
            _sync()
        self._charge(self._timer())
        self._stack.append(name)

    def stop(self, sync: bool = True) -> None:
        """Leave the innermost phase."""
        if sync:
            _sync()
        self._charge(self._timer())
        self._stack.pop()

    @contextlib.contextmanager
    def phase(self, name: str):
        self.start(name)
        try:
            yield
        finally:
            self.stop()

    @contextlib.contextmanager
    def span(self, name: str):
        """An inclusive interval (it does not pause the phases inside it)."""
        _sync()
        t0 = self._timer()
        try:
            yield
        finally:
            _sync()
            self.span_seconds[name] = self.span_seconds.get(name, 0.0) + (self._timer() - t0)

    def totals(self) -> dict:
        """Seconds so far per phase, with the spans under SPANS (the phase open now is charged up
        to this moment)."""
        self._charge(self._timer())
        return {**self.seconds, SPANS: dict(self.span_seconds)}

    @staticmethod
    def since(before: dict, after: dict) -> dict:
        """Seconds per phase between two `totals()` (phases that took no time are left out)."""
        out = {k: v - before.get(k, 0.0) for k, v in after.items() if k != SPANS}
        spans = {k: v - before.get(SPANS, {}).get(k, 0.0) for k, v in after[SPANS].items()}
        out = {k: v for k, v in out.items() if v > 0}
        spans = {k: v for k, v in spans.items() if v > 0}
        return {**out, SPANS: spans} if spans else out


def _sync() -> None:
    # nothing to wait for before Taichi is imported and initialised (this module does not import
    # it: the CLI reads it before it needs Taichi)
    ti = sys.modules.get("taichi")
    if ti is not None and ti.lang.impl.get_runtime().prog is not None:
        ti.sync()


clock = PhaseClock()
