"""Solver settings of a run and per-step statistics."""
from __future__ import annotations

from dataclasses import dataclass

from sim.errors import SimInputError

PRECONDITIONERS = ("two_level", "block_jacobi")
FORCINGS = ("eisenstat_walker", "fixed")


@dataclass(frozen=True)
class SolverSettings:
    dt: float = 5e-3
    gravity: tuple = (0.0, -9.81, 0.0)
    newton_max_iters: int = 16  # a hard step (an impact, a fresh crack) may need more than the usual 2-6
    newton_tol: float = 1e-3  # max |dx| below newton_tol * mean edge length -> converged
    cg_max_iters: int = 500
    cg_tol: float = 1e-4  # tightest relative (M^-1-norm) residual of a solve; Newton stops at cg_tol |g_0|
    cg_check_every: int = 8
    line_search: bool = True
    ground: bool = True
    ground_height: float = 0.0
    ground_stiffness: float = 1.0
    friction: float = 0.5
    max_speed: float = 1e3  # m/s; faster means the step blew up
    preconditioner: str = "two_level"  # or "block_jacobi"
    coarse_aggregates: int = 64  # about this many aggregates over the body's bounding box
    coarse_refresh_steps: int = 1  # recompute A_c every this many steps (and on topology change)
    coarse_weak_link: float = 0.25  # tets degraded below this do not join nodes into an aggregate
    forcing: str = "eisenstat_walker"  # or "fixed": every linear solve to cg_tol
    forcing_max: float = 1e-3  # relative residual of the first (loosest) Newton solve

    def __post_init__(self):
        if self.preconditioner not in PRECONDITIONERS:
            raise SimInputError(f"preconditioner = {self.preconditioner!r}: expected one of {PRECONDITIONERS}")
        if self.forcing not in FORCINGS:
            raise SimInputError(f"forcing = {self.forcing!r}: expected one of {FORCINGS}")
        if self.coarse_aggregates < 1 or self.coarse_refresh_steps < 1 or not 0 < self.forcing_max < 1:
            raise SimInputError("coarse_aggregates, coarse_refresh_steps must be >= 1 and forcing_max in (0, 1)")


@dataclass
class StepStats:
    newton_iters: int = 0
    cg_iters: int = 0
    converged: bool = True  # the step's accepted state met the Newton tolerance (a solve redone in parts counts by its parts)
    substeps: int = 1  # > 1 when a stuck solve was retried with smaller steps
    finite: bool = True  # False when the state went NaN/inf (no retry: the step reports the blow-up)

    def add(self, other: "StepStats") -> None:
        self.newton_iters += other.newton_iters
        self.cg_iters += other.cg_iters
        self.converged = self.converged and other.converged
        self.finite = self.finite and other.finite
