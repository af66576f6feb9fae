"""The inertia node term of the step's incremental potential, for either integrator:

    backward Euler:  E_inertia(x) = sum_i m_i / (2 dt^2) |x_i - x~_i|^2,   x~ = x_n + dt v_n + dt^2 g
    Newmark:         E_inertia(x) = sum_i m_i / (2 beta dt^2) |x_i - x~_i|^2,
                     x~ = x_n + dt v_n + dt^2 ((1/2 - beta) a_n + beta g)

With beta = 1/4 and gamma = 1/2 (the average-acceleration rule: Newmark 1959; its incremental
potential as in Kane et al. 2000) the minimiser x_{n+1} has a_{n+1} = (x_{n+1} - x~) / (beta dt^2) + g
= M^-1 f(x_{n+1}) + g, and v_{n+1} = v_n + dt ((1 - gamma) a_n + gamma a_{n+1}): unconditionally
stable and, for a linear system, free of numerical damping. A node term of the implicit solve
(sim.terms.contract), and the integrator's own: the first term of every solve, it owns the step's
dt, gravity, prediction and the velocities at its end."""
import taichi as ti

from fissure.sim.model.body import FREE, KINEMATIC
from fissure.sim.rigid import rotation
from fissure.sim.terms.contract import Term

vec3 = ti.math.vec3
NEWMARK_BETA, NEWMARK_GAMMA = 0.25, 0.5
INTEGRATORS = {"backward_euler": 0, "newmark": 1}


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
        # friction terms' Newton curvature: their majoriser (1) or exact Hessian (0; sim.terms.contact.ground)
        self.majorise_friction = ti.field(ti.i32, ())
        self.majorise_friction[None] = 1

    def set_time_step(self, dt: float, gravity, integrator: str = "backward_euler") -> None:
        self.dt[None] = dt
        self.gravity[None] = ti.Vector(list(gravity))
        self.newmark[None] = INTEGRATORS[integrator]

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
            if self.body.bc[i] == FREE and self.newmark[None]:
                # Newmark 1959, beta = 1/4: x~ = x_n + dt v_n + dt^2 ((1/2 - beta) a_n + beta g)
                a_mix = (0.5 - NEWMARK_BETA) * self.body.a[i] + NEWMARK_BETA * g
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
        if self.newmark[None]:
            w = self.body.mass[i] / (NEWMARK_BETA * dt * dt)
        return w

    @ti.func
    def end_state(self, i):
        """Newmark's (v_{n+1}, a_{n+1}) of free node i at its solved position (module docstring)."""
        dt = self.dt[None]
        a = (self.body.x[i] - self.x_tilde[i]) / (NEWMARK_BETA * dt * dt) + self.gravity[None]
        v = self.v_start[i] + dt * ((1.0 - NEWMARK_GAMMA) * self.a_start[i] + NEWMARK_GAMMA * a)
        return v, a

    @ti.func
    def energy(self, i):
        d = self.body.x[i] - self.x_tilde[i]
        return 0.5 * self.weight(i) * d.dot(d)

    @ti.func
    def gradient(self, i):
        return self.weight(i) * (self.body.x[i] - self.x_tilde[i])

    @ti.func
    def block(self, i):
        return self.weight(i) * ti.Matrix.identity(float, 3)

    @ti.func
    def product(self, i, v):
        return self.weight(i) * v
