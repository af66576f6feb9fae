"""Solver settings of a run and per-step statistics."""
from __future__ import annotations

from dataclasses import dataclass

from fissure.sim.errors import SimInputError
from fissure.sim.keys import Boolean, Choice, Integer, Real, key

PRECONDITIONERS = ("two_level", "block_jacobi")
INTEGRATORS = ("backward_euler", "newmark")
FORCINGS = ("eisenstat_walker", "fixed")


@dataclass(frozen=True)
class SolverSettings:
    """[solver]: an implicit step (backward Euler or Newmark), Newton iterations each solved by matrix-free
    preconditioned CG (sim.solver.newton). `dt` and `gravity` are the scene's ([scene]); the keys
    without a rule are not read from scene files."""

    dt: float = 5e-3
    gravity: tuple = (0.0, -9.81, 0.0)
    integrator: str = key("backward_euler", Choice(INTEGRATORS), ("time_integrator", "scheme"),
                          doc="`backward_euler`: damps every motion by itself, the more the larger dt (a "
                              "cantilever rings down in a few periods); `newmark`: the average-acceleration "
                              "(trapezoidal) rule, which keeps a vibration's energy, so that a body rings until "
                              "[damping] or contact takes it; through fracture take it with newmark_gamma = 0.7 "
                              "(docs/physics.md#time-stepping)")
    newmark_gamma: float = key(0.5, Real(ge=0.5, le=1.0), ("gamma",),
                               doc="Newmark's gamma (beta = (gamma + 1/2)^2 / 4): 0.5 keeps a vibration's energy; "
                                   "above it the scheme damps the highest frequencies most, the lowest least; 0.7 "
                                   "takes every built-in scene through its fracture (docs/physics.md#time-stepping)")
    quasi_static: bool = key(False, Boolean(), ("static",),
                             doc="solve every step to static equilibrium under the loads, gravity and the grips' "
                                 "positions at its end (inertia off; the answer does not depend on dt); a step whose "
                                 "largest residual force is above `static_tol` times the stiffness scale E h^2 counts as "
                                 "unconverged (docs/physics.md#quasi-static-steps)")
    static_tol: float = key(1e-6, Real(gt=0, lt=1), ("residual_tol",),
                            doc="quasi-static steps: the largest nodal residual force accepted, as a fraction of E h^2 "
                                "(E the stiffest Young's modulus, h the mean edge length)")
    # a hard step (an impact, a fresh crack) may need more than the usual 2-6
    newton_max_iters: int = key(16, Integer(ge=1), ("newton_iters", "max_newton_iters"),
                                doc="Newton iterations per solve at most; a step that has not converged by then is "
                                    "solved again as two, four, then eight sub-steps")
    newton_tol: float = key(1e-3, Real(gt=0), ("newton_tolerance",),
                            doc="Newton stops when no node moves by more than this fraction of the mean edge length "
                                "in an iteration")
    cg_max_iters: int = key(500, Integer(ge=1), ("cg_iters", "max_cg_iters"),
                            doc="CG iterations per Newton iteration at most")
    cg_tol: float = key(1e-4, Real(gt=0, lt=1), ("cg_tolerance",),
                        doc="the tightest relative residual a CG solve is asked for (inexact Newton asks less of early "
                            "iterations, at most 1e-3); Newton also stops as converged once the gradient is below "
                            "`cg_tol` times the step's first gradient")
    cg_check_every: int = key(8, Integer(ge=1), doc="CG reads its residual back from the device every this many iterations")
    line_search: bool = key(True, Boolean(), doc="backtracking line search on the incremental potential")
    max_speed: float = 1e3  # m/s; faster means the step blew up
    preconditioner: str = key("two_level", Choice(PRECONDITIONERS), ("precond",),
                              doc="`two_level`: 3x3 block Jacobi plus a coarse correction on the rigid-body modes of "
                                  "node aggregates (follows cracks; ~5-20x fewer CG iterations on slabs); "
                                  "`block_jacobi` alone is cheaper per iteration and is there for comparison")
    # about this many aggregates over the body's bounding box, and more on a fine mesh: one per
    # `coarse_nodes_per_aggregate` free nodes, so that an aggregate spans about as many cells at
    # every resolution (a two-level method's CG count grows with the aggregates' size in cells)
    coarse_aggregates: int = 64
    coarse_nodes_per_aggregate: int = 100
    coarse_refresh_steps: int = 1  # recompute A_c every this many steps (and on topology change)
    # tets degraded below this do not join nodes into an aggregate: a crack's damaged zone is then
    # fine aggregates (single nodes at most), so the coarse solve holds its soft, nearly loose modes
    coarse_weak_link: float = 0.5
    forcing: str = "eisenstat_walker"  # or "fixed": every linear solve to cg_tol
    forcing_max: float = 1e-3  # relative residual of the first (loosest) Newton solve

    def __post_init__(self):
        if self.integrator not in INTEGRATORS:
            raise SimInputError(f"integrator = {self.integrator!r}: expected one of {INTEGRATORS}")
        if self.preconditioner not in PRECONDITIONERS:
            raise SimInputError(f"preconditioner = {self.preconditioner!r}: expected one of {PRECONDITIONERS}")
        if self.forcing not in FORCINGS:
            raise SimInputError(f"forcing = {self.forcing!r}: expected one of {FORCINGS}")
        if (self.coarse_aggregates < 1 or self.coarse_nodes_per_aggregate < 1 or self.coarse_refresh_steps < 1
                or not 0 < self.forcing_max < 1):
            raise SimInputError("coarse_aggregates, coarse_nodes_per_aggregate, coarse_refresh_steps must be >= 1 "
                                "and forcing_max in (0, 1)")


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
