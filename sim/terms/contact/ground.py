"""Ground plane contact: a node term of the implicit solve (sim.terms.contract), a penalty energy
for the normal direction and the lagged Coulomb friction potential for the tangential one
(sim.terms.contact.penalty), both minimised with the rest of the step, so friction acts on the
whole body through the solve, not node by node after it. Kinematic colliders
(sim.terms.contact.colliders) use the same formulation.

Normal: per node the penalty stiffness is k_i = stiffness * GROUND_PENALTY * m_i / dt^2: with the
default stiffness 1 a node resting on the ground sinks g dt^2 / 100 (0.25 um at dt = 5 ms)."""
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


@ti.data_oriented
class Ground(Term):
    """E = k/2 d^2 per node with penetration d = max(height - y, 0), plus the friction potential."""

    name = "ground"

    def __init__(self, body, inertia):
        self.body = body
        self.dt = inertia.dt
        self.majorise = inertia.majorise_friction
        self.enabled = ti.field(ti.i32, ())
        self.height = ti.field(float, ())
        self.stiffness = ti.field(float, ())
        self.friction = ti.field(float, ())
        self.normal_force = ti.field(float, body.node_capacity)  # lambda_i of the last step

    def configure(self, settings, scale) -> None:
        """`settings`: sim.terms.registry.GroundSettings; no contact history."""
        self.enabled[None] = int(settings.enabled)
        self.height[None] = settings.height
        self.stiffness[None] = settings.stiffness
        self.friction[None] = settings.friction
        self.normal_force.fill(0.0)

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
        k = 0.0
        if self.enabled[None] != 0 and self.body.x[i][1] < self.height[None]:
            dt = self.dt[None]
            k = self.stiffness[None] * GROUND_PENALTY * self.body.mass[i] / (dt * dt)
        return k

    @ti.func
    def _slip(self, i):
        d = self.body.x[i] - self.body.x_prev[i]
        return vec3(d[0], 0.0, d[2])

    @ti.func
    def _eps(self):
        return FRICTION_SLIP_VELOCITY * self.dt[None]

    @ti.func
    def energy(self, i):
        d = self.penetration(i)
        w = self.friction[None] * self.normal_force[i]
        return 0.5 * self.penalty(i) * d * d + friction_energy(self._slip(i), w, self._eps())

    @ti.func
    def gradient(self, i):
        w = self.friction[None] * self.normal_force[i]
        return -self.penalty(i) * self.penetration(i) * UP + friction_gradient(self._slip(i), w, self._eps())

    @ti.func
    def block(self, i):
        w = self.friction[None] * self.normal_force[i]
        return self.penalty(i) * UP.outer_product(UP) + friction_hessian(self._slip(i), UP, w, self._eps(), self.majorise[None] != 0)

    @ti.func
    def product(self, i, v):
        return self.block(i) @ v

    @ti.func
    def finish_velocity(self, i, v):
        """After a step: record the node's normal force for the next step's friction."""
        self.normal_force[i] = self.penalty(i) * self.penetration(i)
        return v
