"""Implicit backward Euler as minimisation of the incremental potential: the Newton policy.

    E(x) = sum_i m_i/(2 dt^2) |x_i - x~_i|^2 + sum_t f_t V_t Psi_t(F_t) + the other terms,
    x~ = x_n + dt v_n + dt^2 g,   v_{n+1} = (x_{n+1} - x_n) / dt

assembled from the terms it is given (sim.terms.contract) by sim.solver.system, solved by matrix-free PCG (sim.solver.pcg)
with the two-level preconditioner (sim.solver.precond / coarse) and a backtracking line search
(sim.solver.line_search). Fixed and kinematic nodes are Dirichlet DOFs.

Newton is inexact: solve k stops at the relative residual eta_k = 0.9 (|g_k| / |g_k-1|)^2
(Eisenstat & Walker 1996, choice 2, with their safeguard), capped at `forcing_max` and floored
at `cg_tol`, with |g| measured in the M^-1 norm; and no solve of a step goes below cg_tol |g_0|
(its first gradient), where Newton stops as converged: the last iterations then cost a few CG
iterations instead of a full solve. Once |g| stalls (no longer halves, after the second
iteration) the rest of the solve asks CG for a tenth of the stalled |g| only: a redistribution
round's re-solve of a crack starts near round-off, and 1e-3 of it would run CG to its cap on
the rounding. Newton also stops when |g| has stalled within 10 cg_tol |g_0|, besides the usual
max |dx| <= newton_tol * h (of the Newton step itself: one that a line-search cap or
backtracking cut short proves nothing). A step whose line search finds no
decrease, or whose Newton solve has not converged in `newton_max_iters`, is redone as two, four,
then eight sub-steps (a shorter step weighs inertia more against the stiff and switching terms, an
impact or a fresh crack, and Newton converges again); a redistribution re-solve (redo) that has
not converged solves the step again from its start in the same halves."""

import numpy as np
import taichi as ti

from fissure.sim.errors import BlowUp
from fissure.sim.model.body import FREE, Body, fill_leading, leading
from fissure.sim.phases import clock
from fissure.sim.reduce import BLOCK, block_bounds, n_blocks, serial_max
from fissure.sim.solver import line_search
from fissure.sim.solver.coarse import CoarseSpace
from fissure.sim.solver.line_search import LineSearch
from fissure.sim.solver.pcg import PCG
from fissure.sim.solver.precond import TwoLevel
from fissure.sim.solver.probes import SolverProbes
from fissure.sim.solver.settings import SolverSettings, StepStats
from fissure.sim.solver.system import IncrementalPotential
from fissure.sim.state import nested, subset

EW_GAMMA = 0.9
QS_TETHER = 1e-6  # a quasi-static step's tether, per E h (make_quasi_static)
# Newton has stalled at round-off (f32 gradients of a large mesh bottom out near 1e-7 of their
# terms) when |g| no longer halves while already within 10 cg_tol |g_0|
STALL, STALL_FLOOR = 0.25, 100.0
# once |g| has stalled, the gradient is at the level Newton can resolve (round-off, or the few
# nodes a crack's fresh faces leave loosely held): the rest of the solve asks CG for this fraction
# of that level only, as Eisenstat & Walker's own forcing term would (0.9 times a ratio above STALL)
STALLED_ETA = 0.1
MAX_STEP_SPLITS = 3  # a stuck step is retried as 2, then 4, then 8 sub-steps


@ti.data_oriented
class ImplicitEuler(SolverProbes):
    def __init__(self, body: Body, law, inertia, node_terms=(), stencil_terms=(),
                 settings: SolverSettings = SolverSettings(), length_scale: float = 1.0):
        """`law` is the body's tet law (sim.terms.elastic.law), `inertia` the integrator's term
        (sim.terms.inertia), `node_terms` and `stencil_terms` the other terms (sim.terms.contract),
        built by the caller (sim.world.pool) for the terms a scene needs: the solver sums them in
        this order and calls their hooks, and compiles nothing else."""
        self.body = body
        self.inertia = inertia
        self.terms = list(node_terms) + list(stencil_terms)
        self.system = IncrementalPotential(body, law, inertia, node_terms, stencil_terms)
        self.pre = TwoLevel(self.system)
        self.pcg = PCG(self.system, self.pre)
        self.search = LineSearch(self.system, self.pcg)
        self.coarse = CoarseSpace(self.pre)
        self.partial = ti.field(float, n_blocks(body.node_capacity))
        # a redo solved in parts keeps the whole step's x_n and x~ here for the rounds after it
        self.kept_x_prev = ti.Vector.field(3, float, body.node_capacity)
        self.kept_x_tilde = ti.Vector.field(3, float, body.node_capacity)
        self.kept_v_start = ti.Vector.field(3, float, body.node_capacity)
        self.kept_a_start = ti.Vector.field(3, float, body.node_capacity)
        self.step_index = 0  # of the step being solved (for messages)
        self.configure(settings, length_scale)

    def configure(self, settings: SolverSettings, length_scale: float) -> None:
        """Settings of the run (runtime values: no recompilation) and reset counters. The terms
        are configured by their owner (sim.world.World)."""
        self.settings = settings
        self.length_scale = float(length_scale)
        self.inertia.set_time_step(settings.dt, settings.gravity, settings.integrator, settings.newmark_gamma)
        self.inertia.set_quasi_static(0.0)
        self.static_force_scale = 0.0  # N: E h^2 in quasi-static steps (make_quasi_static), else 0
        self.system.project[None] = 1
        self.inertia.majorise_friction[None] = 1
        self.total_cg_iters = 0
        self.total_newton_iters = 0
        self.unconverged_steps = 0  # steps whose Newton solve missed its tolerance
        self.backward_euler_next = 0  # Newmark: the next step by backward Euler (dissipate_next_step)
        self.last_step_converged = True
        self.last_step_substepped = False
        self.last_advance = (0.0, settings.dt)  # (start time, dt) of the last solve's step part
        self.substepped_steps = 0  # steps redone as sub-steps
        self.coarse.configure(settings, length_scale)

    def topology_changed(self) -> None:
        """Rebuild the aggregates before the next solve. Call after changing topology or
        boundary conditions behind the solver's back; node splitting (a new node count), released
        kinematic nodes and newly weakened tets are noticed at the start of every step."""
        self.coarse.invalidate()

    def term(self, name: str):
        """The term of that registry name the solver sums (None if it has none)."""
        return next((t for t in self.terms if t.name == name), None)

    def step_start(self) -> tuple[np.ndarray, ...]:
        """x_n, x~, v_n and a_n of the step just solved (numpy): what a redistribution round solves
        for again (redo)."""
        n = self.body.n_nodes
        return tuple(leading(f, n) for f in (self.body.x_prev, self.inertia.x_tilde, self.inertia.v_start,
                                             self.inertia.a_start))

    def set_step_start(self, x_prev: np.ndarray, x_tilde: np.ndarray, v_start: np.ndarray,
                       a_start: np.ndarray) -> None:
        """x_n, x~, v_n and a_n for the next redo (after node splitting: the new nodes take their
        parents')."""
        for field, values in ((self.body.x_prev, x_prev), (self.inertia.x_tilde, x_tilde),
                              (self.inertia.v_start, v_start), (self.inertia.a_start, a_start)):
            fill_leading(field, values, values.dtype)

    COUNTERS = ("total_cg_iters", "total_newton_iters", "unconverged_steps", "substepped_steps")

    def make_quasi_static(self, youngs_modulus: float) -> None:
        """Solve every step to static equilibrium (SolverSettings.quasi_static): inertia off, each
        free node tied to where its step started by a spring of QS_TETHER E h (N/m), a millionth of a
        node's elastic stiffness: it holds a free body's rigid motion, and it pulls on nothing once the
        step has found its equilibrium, so the answer does not depend on dt or on the spring."""
        h = self.length_scale
        self.static_force_scale = youngs_modulus * h * h
        self.inertia.set_quasi_static(QS_TETHER * youngs_modulus * h)

    def static_residual(self) -> float:
        """The largest force left at a free node (N): the gradient of everything but the tether,
        at the current positions (an assembly and a read-back: quasi-static steps only)."""
        n, m = self.body.n_nodes, self.body.n_tets
        self.system.assemble(n, m)
        free = self.body.bc.to_numpy()[:n] == FREE
        g = self.system.grad.to_numpy()[:n]
        pull = self.inertia.tether[None] * (self.body.x.to_numpy()[:n] - self.inertia.x_tilde.to_numpy()[:n])
        residual = np.linalg.norm((g - pull)[free], axis=1)
        return float(residual.max()) if residual.size else 0.0

    def dissipate_next_step(self) -> None:
        """Newmark takes the step after new breaks by backward Euler (docs/physics.md#time-stepping):
        the trapezoidal rule would keep all the energy the broken edges release, and a tear rings
        up until it blows up; one backward Euler step damps the released waves' high frequencies.
        Nothing for backward Euler."""
        self.backward_euler_next = int(self.inertia.integrator == "newmark")

    def snapshot(self) -> dict:
        """Counters, the coarse space's policy and the node terms' lagged data (sim.world.checkpoint)."""
        out = {name: getattr(self, name) for name in self.COUNTERS}
        out["backward_euler_next"] = self.backward_euler_next
        for prefix, part in self._stateful_parts():
            out.update(nested(prefix, part.snapshot()))
        return out

    def restore(self, state: dict) -> None:
        for name in self.COUNTERS:
            setattr(self, name, int(state[name]))
        self.backward_euler_next = int(state.get("backward_euler_next", 0))  # (not in older checkpoints)
        for prefix, part in self._stateful_parts():
            part.restore(subset(state, prefix))

    def _stateful_parts(self):
        return [("coarse", self.coarse)] + [(term.name, term) for term in self.terms]

    @property
    def coarse_refreshes(self) -> int:
        return self.coarse.refreshes

    # -- kernels of the step ------------------------------------------------------------------
    @ti.kernel
    def restore_start(self, n: ti.i32):
        """Positions back to the start of the step (before retrying it in smaller steps)."""
        for i in range(n):
            self.body.x[i] = self.body.x_prev[i]

    @ti.kernel
    def rewind_step(self, n: ti.i32):
        """Back to the start of the step for solving it again in parts: keep x_n, x~, v_n and a_n,
        x = x_n, and v = v_n for the free nodes: backward Euler recovers it from x~ = x_n + dt v_n +
        dt^2 g (as it always has: the same bits), Newmark takes the step's own."""
        dt = self.inertia.dt[None]
        g = self.inertia.gravity[None]
        for i in range(n):
            self.kept_x_prev[i] = self.body.x_prev[i]
            self.kept_x_tilde[i] = self.inertia.x_tilde[i]
            self.kept_v_start[i] = self.inertia.v_start[i]
            self.kept_a_start[i] = self.inertia.a_start[i]
            if self.body.bc[i] == FREE and self.inertia.newmark[None]:
                self.body.v[i] = self.inertia.v_start[i]
                self.body.a[i] = self.inertia.a_start[i]
            elif self.body.bc[i] == FREE:
                self.body.v[i] = (self.inertia.x_tilde[i] - self.body.x_prev[i]) / dt - dt * g
            self.body.x[i] = self.body.x_prev[i]

    @ti.kernel
    def keep_step_start(self, n: ti.i32):
        """x_n, x~, v_n and a_n of the whole step again (after rewind_step and the parts)."""
        for i in range(n):
            self.body.x_prev[i] = self.kept_x_prev[i]
            self.inertia.x_tilde[i] = self.kept_x_tilde[i]
            self.inertia.v_start[i] = self.kept_v_start[i]
            self.inertia.a_start[i] = self.kept_a_start[i]

    @ti.kernel
    def finish_step(self, n: ti.i32) -> float:
        """v = (x - x_n)/dt (Newmark: its v_{n+1} and a_{n+1} for the free nodes, sim.terms.inertia),
        then the node terms' velocity hooks (friction); returns the max speed (1e30 if any is not
        finite)."""
        dt = self.inertia.dt[None]
        nb = (n + BLOCK - 1) // BLOCK
        for blk in range(nb):
            lo, hi = block_bounds(blk, n)
            acc = 0.0
            for i in range(lo, hi):
                v = (self.body.x[i] - self.body.x_prev[i]) / dt
                if self.inertia.quasi_static[None] and self.body.bc[i] == FREE:
                    v = ti.Vector.zero(float, 3)  # (a static state has no motion to carry on)
                if self.inertia.newmark[None] and self.body.bc[i] == FREE:
                    v, a = self.inertia.end_state(i)
                    self.body.a[i] = a
                elif self.inertia.carry_acceleration[None] and self.body.bc[i] == FREE:
                    self.body.a[i] = (v - self.inertia.v_start[i]) / dt
                if self.system.is_dof(i):
                    v = self.system.finish_velocity(i, v)
                self.body.v[i] = v
                s = v.norm()
                if not (s < 1e30):
                    s = 1e30
                acc = ti.max(acc, s)
            self.partial[blk] = acc
        return serial_max(self.partial, nb)

    # -- Newton policy ---------------------------------------------------------------------------
    def begin_step(self, time: float) -> None:
        """Predict x~ (releasing kinematic nodes whose time is up), x = x~, and rebuild the
        aggregates if the topology or the boundary conditions changed."""
        n = self.body.n_nodes
        self.inertia.predict(n, time)
        with clock.phase("contact"):  # (the terms' pair searches; the others' hooks cost nothing)
            for term in self.terms:
                term.begin_step(time, self.inertia.dt[None], n)
        with clock.phase("coarse_setup"):
            if self.coarse.stale(time):
                self.coarse.rebuild()
            elif self.system.stencil_terms:  # their pairs are new each step
                self.coarse.couple()

    def prepare_solve(self, refresh: bool) -> float:
        """Assemble at the current x, refresh the coarse matrix if asked, precondition the
        gradient; returns r0 . z0 (0 when there is nothing to solve)."""
        n, m = self.body.n_nodes, self.body.n_tets
        with clock.phase("assembly"):
            self.system.assemble(n, m)
        if refresh:
            with clock.phase("coarse_setup"):
                self.coarse.refresh()
        with clock.phase("pcg"):
            return self.pcg.start(n, m)

    def forcing_term(self, k: int, rz0: float, rz0_prev: float, eta_prev: float) -> float:
        """Relative CG tolerance of Newton solve k (module docstring)."""
        s = self.settings
        if s.forcing == "fixed":
            return s.cg_tol
        if k == 0 or not rz0_prev > 0:
            return s.forcing_max
        eta = EW_GAMMA * rz0 / rz0_prev  # |g|^2 ratio = (|g_k| / |g_k-1|)^2
        if EW_GAMMA * eta_prev**2 > 0.1:
            eta = max(eta, EW_GAMMA * eta_prev**2)
        return min(max(eta, s.cg_tol), s.forcing_max)

    def step(self, time: float, step_index: int) -> StepStats:
        """Advance one backward-Euler step from `time`. A step whose Newton solve cannot lower the
        incremental potential any more (line search found no decrease) or has not converged is
        redone as two half steps, down to an eighth of dt, before it is accepted as it is. A step that
        a term asks to be solved in parts (a fast collider: Term.substeps) is."""
        s = self.settings
        self.step_index = step_index
        parts = max([term.substeps(self.body.n_nodes, time, s.dt) for term in self.terms], default=1)
        if self.backward_euler_next:
            self.inertia.newmark[None] = 0
        stats = self._advance(time, s.dt / parts, step_index, depth=0)
        for k in range(1, parts):
            stats.add(self._advance(time + k * s.dt / parts, s.dt / parts, step_index, depth=0))
        self.inertia.dt[None] = s.dt
        if self.backward_euler_next:
            self.inertia.resume_integrator()
            self.backward_euler_next = 0
        self.total_cg_iters += stats.cg_iters
        self.total_newton_iters += stats.newton_iters
        self.unconverged_steps += int(not stats.converged)
        self.last_step_converged = stats.converged
        self.substepped_steps += int(stats.substeps > 1)
        self.last_step_substepped = stats.substeps > 1
        return stats

    def _advance(self, time: float, dt: float, step_index: int, depth: int) -> StepStats:
        n = self.body.n_nodes
        self.inertia.dt[None] = dt
        stats, stuck = self._solve_step(time)
        if (stuck or not stats.converged) and stats.finite and depth < MAX_STEP_SPLITS:
            self.restore_start(n)
            half = 0.5 * dt
            first = self._advance(time, half, step_index, depth + 1)
            second = self._advance(time + half, half, step_index, depth + 1)
            accepted = first.converged and second.converged  # the halves' end state is the step's
            first.add(stats)
            first.add(second)
            first.converged = accepted
            first.substeps = first.substeps + second.substeps
            return first
        self._finish(step_index, time + dt)
        return stats

    def _finish(self, step_index: int, time_end: float) -> None:
        """Velocities from the solved positions (finish_step); stops if a node is too fast."""
        vmax = self.finish_step(self.body.n_nodes)
        if not vmax <= self.settings.max_speed:
            raise BlowUp(f"step {step_index} (t = {time_end:.4f} s): {self._fastest_node()} moves at {vmax:.3g} m/s, "
                         f"above {self.settings.max_speed:g} m/s")

    def _fastest_node(self) -> str:
        """Where a blow-up is: the fastest node (a non-finite speed counts as the fastest), where it is
        and where it was at rest (host; only when the run stops)."""
        nodes = self.body.nodes_numpy(("x", "v", "rest"))
        speed = np.nan_to_num(np.linalg.norm(nodes["v"], axis=1), nan=np.inf)
        i = int(np.argmax(speed))
        x, rest = nodes["x"][i], nodes["rest"][i]
        return (f"node {i} at ({x[0]:.3g}, {x[1]:.3g}, {x[2]:.3g}) m "
                f"(at rest ({rest[0]:.3g}, {rest[1]:.3g}, {rest[2]:.3g}) m)")

    def _solve_step(self, time: float) -> tuple[StepStats, bool]:
        """Predict and run Newton at the current dt; returns the stats and whether the line
        search got stuck (no step along the Newton direction lowered the energy)."""
        self.begin_step(time)
        self.last_advance = (time, self.inertia.dt[None])
        stats, stuck = self._newton()
        if self.static_force_scale and stats.converged and stats.finite:
            # a small step is no proof of equilibrium: what is left at the nodes must be small
            stats.converged = self.static_residual() <= self.settings.static_tol * self.static_force_scale
        return stats, stuck

    def redo(self, step_index: int, in_parts: bool = True) -> StepStats:
        """Solve the step just taken (its last part) again, from where it ended and for the same
        x~ (the same x_n, v_n and forces), after fracture weakened tets: the load a step's
        breaks shed reaches the neighbours within that step, as the stress waves that carry it
        cross a body in a small fraction of dt (sim.world's redistribution rounds). A re-solve that
        does not converge solves the step again from its start in parts (_solve_in_parts), unless
        `in_parts` is false (a round over part of the body, which its caller solves again whole)."""
        s = self.settings
        self.step_index = step_index
        time, dt = self.last_advance
        self.inertia.dt[None] = dt
        if self.inertia.integrator == "newmark":
            self.inertia.as_backward_euler(self.body.n_nodes)
        if self.coarse.stale(time + dt):
            with clock.phase("coarse_setup"):
                self.coarse.rebuild()
        stats, _stuck = self._newton(refresh=True)  # stuck: no lower energy along Newton's direction, keep x
        if not stats.converged and stats.finite and in_parts:
            parts = self._solve_in_parts(time, dt, step_index)
            stats.add(parts)
            stats.converged = parts.converged
        # the step's end state is this solve's: it counts as unconverged if this one is
        self.unconverged_steps += int(not stats.converged) - int(not self.last_step_converged)
        self.last_step_converged = stats.converged
        self._finish(step_index, time + dt)
        self.inertia.dt[None] = s.dt
        self.inertia.resume_integrator()
        self.total_cg_iters += stats.cg_iters
        self.total_newton_iters += stats.newton_iters
        return stats

    def _solve_in_parts(self, time: float, dt: float, step_index: int) -> StepStats:
        """The step from its start again as two halves (each split again if it must), with the
        weakened tets; then x_n, x~ and dt of the whole step again, so that the next round's redo
        and the World's carried start (sim.world) see the step they expect."""
        n = self.body.n_nodes
        self.rewind_step(n)
        half = 0.5 * dt
        stats = self._advance(time, half, step_index, depth=1)
        stats.add(self._advance(time + half, half, step_index, depth=1))
        self.keep_step_start(n)
        self.inertia.dt[None] = dt
        self.last_advance = (time, dt)
        self.substepped_steps += int(not self.last_step_substepped)
        self.last_step_substepped = True
        return stats

    def _newton(self, refresh: bool = False) -> tuple[StepStats, bool]:
        s = self.settings
        n, m = self.body.n_nodes, self.body.n_tets
        stats = StepStats(converged=False)
        refresh = self.coarse.refresh_due() or refresh
        tol = s.newton_tol * self.length_scale
        rz0_prev, eta, floor, stalled = 0.0, s.forcing_max, 0.0, 0.0
        for k in range(s.newton_max_iters):
            stats.newton_iters += 1
            rz0 = self.prepare_solve(refresh and k == 0)
            if not np.isfinite(rz0):  # (a NaN would read as converged: CG stops at once, dx = 0)
                raise BlowUp(f"step {self.step_index} (t = {sum(self.last_advance):.4f} s): the Newton system is not "
                             f"finite (a NaN or an overflow in its gradient or its Hessian)")
            stalling = k > 0 and rz0 > STALL * rz0_prev  # |g| no longer halves (r.z stays above a quarter)
            if k > 0 and (rz0 <= floor or (stalling and rz0 <= STALL_FLOOR * floor)):
                stats.converged = True  # |g_k| <= cg_tol |g_0|, or stalled at round-off near it
                break
            eta = self.forcing_term(k, rz0, rz0_prev, eta)
            if k == 0 and s.forcing != "fixed":
                floor = s.cg_tol**2 * rz0
            if k > 1 and stalling and s.forcing != "fixed":
                stalled = max(stalled, STALLED_ETA**2 * rz0)
            rz0_prev = rz0
            with clock.phase("pcg"):
                stats.cg_iters += self.pcg.run(n, m, eta, max(floor, stalled), s.cg_max_iters, s.cg_check_every)
            with clock.phase("line_search"):
                max_dx = self.line_search(tol)
            if max_dx == line_search.NON_FINITE:
                stats.finite = False  # nothing to retry: finish_step reports the blow-up
                return stats, False
            if max_dx == line_search.STUCK:
                return stats, True
            if max_dx <= tol and self.search.direction_size <= tol:
                stats.converged = True  # (a step cut short by a cap or by backtracking is no proof)
                break
        return stats, False

    def line_search(self, tol: float = 0.0) -> float:
        """Move x along the PCG's dx (sim.solver.line_search); returns the accepted max |alpha dx|,
        or line_search.STUCK / NON_FINITE."""
        n = self.body.n_nodes
        if not self.settings.line_search:
            return self.search.full_step(n)
        return self.search.search(n, self.body.n_tets, tol, self.length_scale)
