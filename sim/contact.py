"""Ground plane contact: a node term of the implicit solve (sim.energies.inertia describes node
terms), a penalty energy for the normal direction and a lagged Coulomb friction potential for the
tangential one, both minimised with the rest of the step, so friction acts on the whole body
through the solve, not node by node after it.

Normal: per node the penalty stiffness is k_i = stiffness * GROUND_PENALTY * m_i / dt^2: with the
default stiffness 1 a node resting on the ground sinks g dt^2 / 100 (0.25 um at dt = 5 ms).

Friction (the lagged friction potential of Li et al. 2020, "Incremental Potential Contact", eq. 15):
    D_i(x) = friction * lambda_i * eps * f0(|u_i| / eps),   u_i = tangential part of x_i - x_i^n,
with lambda_i the normal force of node i at the end of the last step (held fixed within the
step, so D is a potential the line search can use; a force, not a penetration, so a step redone
as sub-steps with their stiffer penalty does not multiply it), eps = FRICTION_SLIP_VELOCITY * dt, and f0 the C1 smoothing
of |y| (f0(y) = y for y >= 1, -y^3/3 + y^2 + 1/3 below): Coulomb's law with kinetic friction
for slips above eps per step and a stiff static regime below, where a node can creep at most
FRICTION_SLIP_VELOCITY."""
import taichi as ti

vec3 = ti.math.vec3
mat3 = ti.math.mat3
GROUND_PENALTY = 100.0
FRICTION_SLIP_VELOCITY = 1e-3  # m/s: below it friction is static (smoothed)


@ti.data_oriented
class Ground:
    """E = k/2 d^2 per node with penetration d = max(height - y, 0), plus the friction potential."""

    name = "ground"

    def __init__(self, body, inertia):
        self.body = body
        self.dt = inertia.dt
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

    @ti.func
    def _penalty_at(self, i, y):
        k = 0.0
        if self.enabled[None] != 0 and y < self.height[None]:
            dt = self.dt[None]
            k = self.stiffness[None] * GROUND_PENALTY * self.body.mass[i] / (dt * dt)
        return k

    @ti.func
    def penetration(self, i):
        return ti.max(self.height[None] - self.body.x[i][1], 0.0)

    @ti.func
    def penalty(self, i):
        return self._penalty_at(i, self.body.x[i][1])

    @ti.func
    def _friction_weight(self, i):
        """friction * lambda_i and the slip scale eps."""
        return self.friction[None] * self.normal_force[i], FRICTION_SLIP_VELOCITY * self.dt[None]

    @ti.func
    def _slip(self, i):
        d = self.body.x[i] - self.body.x_prev[i]
        return ti.math.vec2(d[0], d[2])

    @ti.func
    def energy(self, i):
        d = self.penetration(i)
        w, eps = self._friction_weight(i)
        y = self._slip(i).norm() / eps
        f0 = y
        if y < 1.0:
            f0 = -y * y * y / 3.0 + y * y + 1.0 / 3.0
        return 0.5 * self.penalty(i) * d * d + w * eps * f0

    @ti.func
    def _f1_over_y(self, i):
        """f0'(y) / y times w / eps: the factor from slip u to the friction force (finite at 0)."""
        w, eps = self._friction_weight(i)
        y = self._slip(i).norm() / eps
        r = 2.0 - y
        if y >= 1.0:
            r = 1.0 / y
        return w / eps * r

    @ti.func
    def gradient(self, i):
        u = self._slip(i)
        c = self._f1_over_y(i)
        return vec3(c * u[0], -self.penalty(i) * self.penetration(i), c * u[1])

    @ti.func
    def block(self, i):
        """Exact Hessian, PSD: w/eps [f1/y (I - uu^T) + f1' uu^T] in the tangent plane (f1' >= 0)."""
        K = mat3(0.0)
        K[1, 1] = self.penalty(i)
        w, eps = self._friction_weight(i)
        if w > 0:
            u = self._slip(i)
            y = u.norm() / eps
            along = 0.0  # f1'(y)
            if y < 1.0:
                along = 2.0 - 2.0 * y
            c = self._f1_over_y(i)
            n = u.norm()
            uu = ti.math.mat2(0.0)
            if n > 0:
                uhat = u / n
                uu = uhat.outer_product(uhat)
            T = c * (ti.math.mat2([[1.0, 0.0], [0.0, 1.0]]) - uu) + w / eps * along * uu
            K[0, 0], K[0, 2], K[2, 0], K[2, 2] = T[0, 0], T[0, 1], T[1, 0], T[1, 1]
        return K

    @ti.func
    def product(self, i, v):
        return self.block(i) @ v

    @ti.func
    def finish_velocity(self, i, v):
        """After a step: record the node's normal force for the next step's friction."""
        self.normal_force[i] = self.penalty(i) * self.penetration(i)
        return v
