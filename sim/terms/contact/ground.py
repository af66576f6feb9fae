"""Ground plane contact: a node term of the implicit solve (sim.terms.inertia describes node
terms), a penalty energy for the normal direction and a lagged Coulomb friction potential for the
tangential one, both minimised with the rest of the step, so friction acts on the whole body
through the solve, not node by node after it. Kinematic colliders (sim.terms.contact.colliders) use the same
formulation.

Normal: per node the penalty stiffness is k_i = stiffness * GROUND_PENALTY * m_i / dt^2: with the
default stiffness 1 a node resting on the ground sinks g dt^2 / 100 (0.25 um at dt = 5 ms).

Friction (the lagged friction potential of Li et al. 2020, "Incremental Potential Contact", eq. 15):
    D_i(x) = friction * lambda_i * eps * f0(|u_i| / eps),   u_i = tangential part of x_i - x_i^n,
with lambda_i the normal force of node i at the end of the last step (held fixed within the
step, so D is a potential the line search can use; a force, not a penetration, so a step redone
as sub-steps with their stiffer penalty does not multiply it), eps = FRICTION_SLIP_VELOCITY * dt,
and f0 the C1 smoothing of |y| (f0(y) = y for y >= 1, -y^3/3 + y^2 + 1/3 below): Coulomb's law
with kinetic friction for slips above eps per step and a stiff static regime below, where a node
can creep at most FRICTION_SLIP_VELOCITY."""
import taichi as ti

from sim.model.body import fill_leading, leading

vec3 = ti.math.vec3
mat3 = ti.math.mat3
GROUND_PENALTY = 100.0
FRICTION_SLIP_VELOCITY = 1e-3  # m/s: below it friction is static (smoothed)
UP = vec3(0.0, 1.0, 0.0)


@ti.func
def friction_energy(u, w, eps):
    """w eps f0(|u| / eps) for the tangential slip u, w = friction * lambda."""
    y = u.norm() / eps
    f0 = y
    if y < 1.0:
        f0 = -y * y * y / 3.0 + y * y + 1.0 / 3.0
    return w * eps * f0


@ti.func
def _force_factor(y):
    """f0'(y) / y (finite at 0: the static regime's stiffness)."""
    r = 2.0 - y
    if y >= 1.0:
        r = 1.0 / y
    return r


@ti.func
def friction_gradient(u, w, eps):
    return w / eps * _force_factor(u.norm() / eps) * u


@ti.func
def friction_hessian(u, n, w, eps, majorise):
    """The friction potential's curvature for Newton (`majorise`, runtime, as a solve uses it):
    w/eps f1(y)/y P in the tangent plane P = I - n n^T of the unit normal n (y = |u| / eps,
    f1 = f0'), the exact curvature across the slip and more than the exact one (f1', 0 when
    kinetic) along it. It is the quadratic that majorises D about u (iteratively reweighted least
    squares: f1(y)/y falls with y), so a Newton step does not carry a sliding node past the point
    where it stops: with the exact curvature, zero along the slip, the steps of a node coming to
    rest swing it back and forth across the static regime, eps = FRICTION_SLIP_VELOCITY dt wide,
    far below the Newton tolerance, and Newton does not converge. Without `majorise`: the exact
    Hessian w/eps [f1/y (P - uu^T) + f1' uu^T] (u-hat = u / |u|; finite-difference tests)."""
    K = mat3(0.0)
    if w > 0:
        y = u.norm() / eps
        P = ti.Matrix.identity(float, 3) - n.outer_product(n)
        K = w / eps * _force_factor(y) * P
        if not majorise and y > 0:
            uhat = u / u.norm()
            along = 0.0  # f1'(y)
            if y < 1.0:
                along = 2.0 - 2.0 * y
            K += w / eps * (along - _force_factor(y)) * uhat.outer_product(uhat)
    return K


@ti.data_oriented
class Ground:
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

    def configure(self, enabled: bool, height: float, stiffness: float, friction: float) -> None:
        self.enabled[None] = int(enabled)
        self.height[None] = height
        self.stiffness[None] = stiffness
        self.friction[None] = friction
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
