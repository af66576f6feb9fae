"""Backtracking (Armijo) line search on the incremental potential along the Newton direction.

The first trial step is the full step, or the largest fraction of it that every step-capping
energy term allows (sim.solver.system.max_step: a barrier keeps its iterates feasible). A step is
accepted when E(x + alpha dx) <= E(x) + 1e-4 alpha grad.dx; otherwise alpha halves, up to
HALVINGS times. It never accepts an energy increase: when no step lowers E, x goes back where it
was. A direction that a term caps at nothing (a collider's node at its depth limit, heading deeper)
is stuck at once: the Newton policy then splits the step, not 16 Newton iterations that each move nothing."""
import numpy as np
import taichi as ti

from fissure.sim.reduce import BLOCK, block_bounds, n_blocks, serial_max, serial_sum

HALVINGS = 12
ARMIJO = 1e-4
STUCK, NON_FINITE = -1.0, -2.0  # results of search() besides an accepted max |alpha dx|


@ti.data_oriented
class LineSearch:
    def __init__(self, system, pcg):
        self.system = system
        self.body = system.body
        self.dx = pcg.dx
        nc = self.body.node_capacity
        self.x_start = ti.Vector.field(3, float, nc)
        self.direction_size = 0.0  # max |dx| of the last search's direction (before any cap)
        self.partial = ti.field(float, n_blocks(nc))

    @ti.kernel
    def begin(self, n: ti.i32) -> float:
        """Remember x; return grad . dx (negative for a descent direction)."""
        nb = (n + BLOCK - 1) // BLOCK
        for blk in range(nb):
            lo, hi = block_bounds(blk, n)
            acc = 0.0
            for i in range(lo, hi):
                self.x_start[i] = self.body.x[i]
                acc += self.system.grad[i].dot(self.dx[i])
            self.partial[blk] = acc
        return serial_sum(self.partial, nb)

    @ti.kernel
    def set_trial(self, n: ti.i32, alpha: float) -> float:
        """x = x_start + alpha dx on the DOFs; returns max_i |alpha dx_i|."""
        nb = (n + BLOCK - 1) // BLOCK
        for blk in range(nb):
            lo, hi = block_bounds(blk, n)
            acc = 0.0
            for i in range(lo, hi):
                if self.system.is_dof(i):
                    step = alpha * self.dx[i]
                    self.body.x[i] = self.x_start[i] + step
                    acc = ti.max(acc, step.norm())
            self.partial[blk] = acc
        return serial_max(self.partial, nb)

    def first_step(self, n: int) -> float:
        if not (self.system.step_capped_terms or self.system.stencil_terms):
            return 1.0
        return float(self.system.max_step(n, self.dx))

    def search(self, n: int, m: int, tol: float, length_scale: float) -> float:
        """Returns the accepted max |alpha dx|; 0 when no step lowers E but the full step was
        within `tol` anyway (converged to round-off); STUCK when no step lowers E (an inexact or
        spoiled direction: accepting it would let energy in); NON_FINITE for a NaN/inf state."""
        e0 = self.system.energy(n, m)
        slope = self.begin(n)
        if not (np.isfinite(e0) and np.isfinite(slope)):
            return NON_FINITE
        alpha, full = self.first_step(n), None
        if not alpha > 0:  # a term allows no step along dx at all (a node at its depth limit
            return STUCK   # heading deeper): Newton would repeat this direction to no end
        for _ in range(HALVINGS if slope < 0 else 1):
            max_dx = self.set_trial(n, alpha)
            if full is None:
                full = max_dx
                self.direction_size = max_dx / alpha if alpha > 0 else np.inf
            e = self.system.energy(n, m)
            if slope < 0 and e <= e0 + ARMIJO * alpha * slope:
                return max_dx
            if max_dx <= 1e-9 * length_scale:
                break
            alpha *= 0.5
        self.set_trial(n, 0.0)
        return 0.0 if full <= tol else STUCK

    def full_step(self, n: int) -> float:
        """x += dx without a search (line_search = false); returns max |dx|."""
        self.begin(n)
        self.direction_size = self.set_trial(n, 1.0)
        return self.direction_size
