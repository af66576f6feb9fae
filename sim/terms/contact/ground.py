"""Ground plane contact: a node term of the implicit solve (sim.terms.contract), a penalty energy
for the normal direction and the lagged Coulomb friction potential for the tangential one
(sim.terms.contact.penalty), both minimised with the rest of the step, so friction acts on the
whole body through the solve, not node by node after it. Kinematic colliders
(sim.terms.contact.colliders) use the same formulation.

Normal: per node the penalty stiffness is k_i = stiffness * GROUND_PENALTY * m_i / dt^2. With the
penalty alone (`resting = "penalty"`) a node carrying the weight W_i sinks W_i / k_i: g dt^2 / 100
(0.25 um at dt = 5 ms) for its own weight, more for a node under a tall body (the weight grows
with the height above it, its mass falls with the cell). With `resting = "multiplier"` (`auto`
with backward Euler) the step's normal force lambda_i is carried into the next step, an augmented
Lagrangian over the steps (Nocedal & Wright 2006, Numerical Optimization, sec. 17.4; Simo &
Laursen 1992 for contact): with gap g = y - height,

    E_i = (max(0, lambda_i - k_i g)^2 - lambda_i^2) / (2 k_i),   lambda_i <- max(0, lambda_i - k_i g)

after each step, so a resting node's lambda_i grows to the weight it carries and its penetration
falls to zero geometrically, the faster the stiffer the penalty against the body's own stiffness.
lambda_i = 0 is the penalty (E = k d^2 / 2 for a penetration d = -g). The same lambda_i is the
lagged normal force of the friction."""
import taichi as ti

from fissure.sim.model.body import fill_leading, leading
from fissure.sim.terms.contact.penalty import (
    FRICTION_SLIP_VELOCITY,
    GROUND_PENALTY,
    friction_energy,
    friction_gradient,
    friction_hessian,
)
from fissure.sim.terms.contract import Term

vec3 = ti.math.vec3
UP = vec3(0.0, 1.0, 0.0)


def carries_force(resting: str, integrator: str) -> bool:
    """Whether the ground carries each node's force from step to step (GroundSettings.resting):
    `auto` does with backward Euler, not with Newmark (with the carried force a box dropped on the
    ground at dt = 5 ms leaves it at about half its speed, against 0.9 with the penalty alone:
    docs/physics.md#contact)."""
    return resting == "multiplier" or (resting == "auto" and integrator != "newmark")


@ti.data_oriented
class Ground(Term):
    """Per node E = k/2 d^2 with penetration d = max(height - y, 0), or with a carried force the
    augmented Lagrangian's energy (module docstring), plus the friction potential."""

    name = "ground"

    def __init__(self, body, inertia):
        self.body = body
        self.inertia = inertia
        self.dt = inertia.dt
        self.majorise = inertia.majorise_friction
        self.enabled = ti.field(ti.i32, ())
        self.height = ti.field(float, ())
        self.stiffness = ti.field(float, ())
        self.friction = ti.field(float, ())
        self.normal_force = ti.field(float, body.node_capacity)  # lambda_i of the last step
        self.carried = ti.field(ti.i32, ())  # 1: the multiplier carries lambda_i into the step's energy
        self.carries = False
        self.step_force = ti.field(float, body.node_capacity)  # lambda_i at the step's start (redos keep it)

    def configure(self, settings, scale) -> None:
        """`settings`: sim.terms.registry.GroundSettings; no contact history."""
        self.enabled[None] = int(settings.enabled)
        self.height[None] = settings.height
        self.stiffness[None] = settings.stiffness
        self.friction[None] = settings.friction
        self.carries = carries_force(settings.resting, self.inertia.integrator)  # (host copy: begin_step)
        self.carried[None] = int(self.carries)
        self.normal_force.fill(0.0)
        self.step_force.fill(0.0)

    def begin_step(self, time: float, dt: float, n_nodes: int) -> None:
        if self.carries:
            self._keep_step_force(n_nodes)

    @ti.kernel
    def _keep_step_force(self, n: ti.i32):
        for i in range(n):
            self.step_force[i] = self.normal_force[i]

    def snapshot(self) -> dict:
        """Friction's lagged normal forces (sim.world.checkpoint)."""
        return {"normal_force": leading(self.normal_force, self.body.n_nodes)}

    def restore(self, state: dict) -> None:
        fill_leading(self.normal_force, state["normal_force"], state["normal_force"].dtype)

    @ti.func
    def penetration(self, i):
        return ti.max(self.height[None] - self.body.x[i][1], 0.0)

    @ti.func
    def penalty(self, i):
        """k_i where the node is in contact (penalty: below the ground; multiplier: where
        lambda_i - k_i g > 0), else 0."""
        k = 0.0
        if self.enabled[None] != 0:
            stiff = self._stiffness(i)
            gap = self.body.x[i][1] - self.height[None]
            if gap < 0 or self.carried_force(i) - stiff * gap > 0:
                k = stiff
        return k

    @ti.func
    def carried_force(self, i):
        lam = 0.0
        if self.carried[None] != 0:
            lam = self.step_force[i]
        return lam

    @ti.func
    def _friction_weight(self, i):
        """mu lambda_i: the normal force of the step's start (penalty: the last solve's end)."""
        lam = self.normal_force[i]
        if self.carried[None] != 0:
            lam = self.step_force[i]
        return self.friction[None] * lam

    @ti.func
    def _slip(self, i):
        d = self.body.x[i] - self.body.x_prev[i]
        return vec3(d[0], 0.0, d[2])

    @ti.func
    def _eps(self):
        return FRICTION_SLIP_VELOCITY * self.dt[None]

    @ti.func
    def _stiffness(self, i):
        dt = self.dt[None]
        return self.stiffness[None] * GROUND_PENALTY * self.body.mass[i] / (dt * dt)

    @ti.func
    def normal_energy(self, i):
        lam = self.carried_force(i)
        e = 0.0
        if lam > 0:
            k = self._stiffness(i)
            gap = self.body.x[i][1] - self.height[None]
            e = (ti.max(lam - k * gap, 0.0) ** 2 - lam * lam) / (2.0 * k)
        else:
            d = self.penetration(i)
            e = 0.5 * self.penalty(i) * d * d
        return e

    @ti.func
    def normal_push(self, i):
        """The ground's upward force on node i now: k d (penalty), max(0, lambda - k g) (multiplier)."""
        lam = self.carried_force(i)
        f = 0.0
        if lam > 0:
            f = ti.max(lam - self._stiffness(i) * (self.body.x[i][1] - self.height[None]), 0.0)
        else:
            f = self.penalty(i) * self.penetration(i)
        return f

    @ti.func
    def energy(self, i):
        w = self._friction_weight(i)
        return self.normal_energy(i) + friction_energy(self._slip(i), w, self._eps())

    @ti.func
    def gradient(self, i):
        w = self._friction_weight(i)
        return -self.normal_push(i) * UP + friction_gradient(self._slip(i), w, self._eps())

    @ti.func
    def block(self, i):
        w = self._friction_weight(i)
        return self.penalty(i) * UP.outer_product(UP) + friction_hessian(self._slip(i), UP, w, self._eps(), self.majorise[None] != 0)

    @ti.func
    def product(self, i, v):
        return self.block(i) @ v

    @ti.func
    def finish_velocity(self, i, v):
        """After a step: record the node's normal force for the next step's friction."""
        self.normal_force[i] = self.normal_push(i)
        return v
