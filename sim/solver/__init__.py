"""The implicit solve: backward Euler as minimisation of the incremental potential, by inexact
Newton (newton) with matrix-free PCG (pcg), a two-level preconditioner (precond, aggregates,
coarse) and a backtracking line search (line_search), over the terms that system.py assembles
(sim.terms.contract). The package itself loads no Taichi: its settings are read by scene checks."""
from fissure.sim.solver.settings import SolverSettings, StepStats

__all__ = ["SolverSettings", "StepStats"]
