"""The implicit solve: backward Euler as minimisation of the incremental potential, by inexact
Newton (newton) with matrix-free PCG (pcg), a two-level preconditioner (precond, aggregates,
coarse) and a backtracking line search (line_search), over the energy terms that system.py
assembles (sim.terms)."""
from sim.solver.newton import ImplicitEuler
from sim.solver.settings import SolverSettings, StepStats

__all__ = ["ImplicitEuler", "SolverSettings", "StepStats"]
