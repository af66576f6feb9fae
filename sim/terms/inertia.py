"""The inertia node term of the step's incremental potential, for either integrator:

    backward Euler:  E_inertia(x) = sum_i m_i / (2 dt^2) |x_i - x~_i|^2,   x~ = x_n + dt v_n + dt^2 g
    Newmark:         E_inertia(x) = sum_i m_i / (2 beta dt^2) |x_i - x~_i|^2,
                     x~ = x_n + dt v_n + dt^2 ((1/2 - beta) a_n + beta g)

With beta = 1/4 and gamma = 1/2 (the average-acceleration rule: Newmark 1959; its incremental
potential as in Kane et al. 2000) the minimiser x_{n+1} has a_{n+1} = (x_{n+1} - x~) / (beta dt^2) + g
= M^-1 f(x_{n+1}) + g, and v_{n+1} = v_n + dt ((1 - gamma) a_n + gamma a_{n+1}): unconditionally
stable and, for a linear system, free of numerical damping; gamma > 1/2 with beta = (gamma + 1/2)^2 / 4
damps the high frequencies most (newmark_beta). The redistribution rounds of a step whose edges
broke, and the step after it, are taken by backward Euler (as_backward_euler; sim.solver.newton's
dissipate_next_step). A node term of the implicit solve
(sim.terms.contract), and the integrator's own: the first term of every solve, it owns the step's
dt, gravity, prediction and the velocities at its end."""
import taichi as ti

from fissure.sim.model.body import FREE, KINEMATIC
from fissure.sim.rigid import rotation
from fissure.sim.terms.contract import Term

vec3 = ti.math.vec3
NEWMARK_GAMMA = 0.5  # the average-acceleration rule's (beta = 1/4)
INTEGRATORS = {"backward_euler": 0, "newmark": 1}


def newmark_beta(gamma: float) -> float:
    """beta = (gamma + 1/2)^2 / 4: unconditionally stable for every gamma >= 1/2, and for gamma > 1/2
    the most damping of the highest frequencies (Hughes 2000, sec. 9.1); 1/4 at gamma = 1/2."""
    return 0.25 * (gamma + 0.5) ** 2


@ti.data_oriented
class Inertia(Term):
    name = "inertia"

    def __init__(self, body):
        self.body = body
        self.x_tilde = ti.Vector.field(3, float, body.node_capacity)
        # v_n and a_n of the step (Newmark's end velocity reads them; a redo may rewrite v meanwhile)
        self.v_start = ti.Vector.field(3, float, body.node_capacity)
        self.a_start = ti.Vector.field(3, float, body.node_capacity)
        self.dt = ti.field(float, ())
        self.gravity = ti.Vector.field(3, float, ())
        self.newmark = ti.field(ti.i32, ())  # 0: backward Euler, 1: Newmark (a runtime value: one kernel for both)
        # 1 for Newmark, also in a step it takes by backward Euler (one whose edges broke: the step's
        # a_{n+1} is then (v_{n+1} - v_n) / dt, backward Euler's own)
        self.carry_acceleration = ti.field(ti.i32, ())
        self.beta = ti.field(float, ())
        self.gamma = ti.field(float, ())
        # friction terms' Newton curvature: their majoriser (1) or exact Hessian (0; sim.terms.contact.ground)
        self.majorise_friction = ti.field(ti.i32, ())
        self.majorise_friction[None] = 1
        self.integrator = "backward_euler"
        # quasi-static steps (SolverSettings.quasi_static): inertia off; each free node tethered to
        # where the step started by a spring of this stiffness (N/m), and its weight a load of its own
        self.quasi_static = ti.field(ti.i32, ())
        self.tether = ti.field(float, ())

    def set_time_step(self, dt: float, gravity, integrator: str = "backward_euler",
                      gamma: float = NEWMARK_GAMMA) -> None:
        self.dt[None] = dt
        self.gamma[None] = gamma
        self.beta[None] = newmark_beta(gamma)
        self.gravity[None] = ti.Vector(list(gravity))
        self.newmark[None] = self.carry_acceleration[None] = INTEGRATORS[integrator]
        self.integrator = integrator

    @ti.kernel
    def as_backward_euler(self, n: ti.i32):
        """The step again by backward Euler: its x~ = x_n + dt v_n + dt^2 g from the step's own x_n and
        v_n. Newmark solves a step whose edges broke this way (docs/physics.md#time-stepping): the
        trapezoidal rule keeps all the energy a crack releases, and a tear then rings up until it
        blows up; backward Euler damps the released waves' high frequencies in that step."""
        dt = self.dt[None]
        g = self.gravity[None]
        self.newmark[None] = 0
        for i in range(n):
            if self.body.bc[i] == FREE:
                self.x_tilde[i] = self.body.x_prev[i] + dt * self.v_start[i] + dt * dt * g

    def set_quasi_static(self, tether: float) -> None:
        """Solve every step to static equilibrium (tether > 0: its spring's stiffness, N/m) or
        dynamically (0)."""
        self.quasi_static[None] = int(tether > 0)
        self.tether[None] = tether
        if tether > 0:  # (no Newmark state: a static step carries no motion)
            self.newmark[None] = self.carry_acceleration[None] = 0
            self.integrator = "backward_euler"

    def resume_integrator(self) -> None:
        self.newmark[None] = self.carry_acceleration[None]

    @ti.kernel
    def predict(self, n: ti.i32, time: float):
        """x~ = x + dt v + dt^2 g for free nodes; Dirichlet nodes go to their prescribed place;
        kinematic nodes whose time is up are released with their prescribed velocity."""
        dt = self.dt[None]
        g = self.gravity[None]
        for i in range(n):
            self.body.x_prev[i] = self.body.x[i]
            if self.body.bc[i] == KINEMATIC and time >= self.body.bc_until[i]:
                self.body.bc[i] = FREE
                self.body.v[i] = self.held_velocity(i, time)
                self.body.a[i] = g  # (Newmark's: its acceleration so far is the grip's, taken as none)
            self.v_start[i] = self.body.v[i]
            self.a_start[i] = self.body.a[i]
            if self.body.bc[i] == FREE and self.quasi_static[None]:
                self.x_tilde[i] = self.body.x[i]  # (the tether's anchor; gravity is a load: static_load)
            elif self.body.bc[i] == FREE and self.newmark[None]:
                # Newmark 1959, beta = 1/4: x~ = x_n + dt v_n + dt^2 ((1/2 - beta) a_n + beta g)
                a_mix = (0.5 - self.beta[None]) * self.body.a[i] + self.beta[None] * g
                self.x_tilde[i] = self.body.x[i] + dt * self.body.v[i] + dt * dt * a_mix
            elif self.body.bc[i] == FREE:
                self.x_tilde[i] = self.body.x[i] + dt * self.body.v[i] + dt * dt * g
            elif self.body.bc[i] == KINEMATIC:
                self.x_tilde[i] = self.held_position(i, time, dt)
            else:
                self.x_tilde[i] = self.body.x[i]
            self.body.x[i] = self.x_tilde[i]

    @ti.func
    def held_position(self, i, time, dt):
        """Where kinematic node i is at time + dt: x(t) = p + u t + R(w t) (X - p) (a rigid motion:
        R by Rodrigues' rotation formula, X the rest position, p the pivot), computed afresh from X
        so a turning node does not drift off its path; a node that only translates steps on from
        where it is, x + dt u (as it always has: the same bits)."""
        u = self.body.bc_velocity[i]
        w = self.body.bc_angular_velocity[i]
        x = self.body.x[i] + dt * u
        if w.norm_sqr() > 0:
            t = time + dt
            p = self.body.bc_pivot[i]
            x = p + t * u + rotation(t * w) @ (self.body.rest[i] - p)
        return x

    @ti.func
    def held_velocity(self, i, time):
        """The rigid motion's velocity of kinematic node i at `time`: v = u + w x (x(t) - c(t)),
        c(t) = p + u t the moving pivot, x(t) - c(t) = R(w t) (X - p)."""
        u = self.body.bc_velocity[i]
        w = self.body.bc_angular_velocity[i]
        v = u
        if w.norm_sqr() > 0:
            p = self.body.bc_pivot[i]
            v = u + w.cross(rotation(time * w) @ (self.body.rest[i] - p))
        return v

    @ti.func
    def weight(self, i):
        dt = self.dt[None]
        w = self.body.mass[i] / (dt * dt)
        if self.quasi_static[None]:
            w = self.tether[None]
        elif self.newmark[None]:
            w = self.body.mass[i] / (self.beta[None] * dt * dt)
        return w

    @ti.func
    def static_load(self, i):
        """The node's weight m g where a quasi-static step carries it (zero otherwise: the
        prediction x~ does)."""
        f = ti.Vector.zero(float, 3)
        if self.quasi_static[None]:
            f = self.body.mass[i] * self.gravity[None]
        return f

    @ti.func
    def end_state(self, i):
        """Newmark's (v_{n+1}, a_{n+1}) of free node i at its solved position (module docstring)."""
        dt = self.dt[None]
        a = (self.body.x[i] - self.x_tilde[i]) / (self.beta[None] * dt * dt) + self.gravity[None]
        v = self.v_start[i] + dt * ((1.0 - self.gamma[None]) * self.a_start[i] + self.gamma[None] * a)
        return v, a

    @ti.func
    def energy(self, i):
        d = self.body.x[i] - self.x_tilde[i]
        return 0.5 * self.weight(i) * d.dot(d) - self.static_load(i).dot(d)

    @ti.func
    def gradient(self, i):
        return self.weight(i) * (self.body.x[i] - self.x_tilde[i]) - self.static_load(i)

    @ti.func
    def block(self, i):
        return self.weight(i) * ti.Matrix.identity(float, 3)

    @ti.func
    def product(self, i, v):
        return self.weight(i) * v
