"""Ground plane contact: a node term of the implicit solve (sim.energies.inertia describes node
terms) with a penalty energy, so the line search sees it, plus Coulomb friction applied to the
velocity after each step.

Per node the penalty stiffness is k_i = stiffness * GROUND_PENALTY * m_i / dt^2: with the default
stiffness 1 a node resting on the ground sinks g dt^2 / 100 (0.25 um at dt = 5 ms)."""
import taichi as ti

vec3 = ti.math.vec3
mat3 = ti.math.mat3
GROUND_PENALTY = 100.0


@ti.func
def coulomb_friction(v, normal_impulse_per_mass, friction):
    """Remove up to friction * |normal impulse| / m of the tangential (x, z) velocity."""
    vt = ti.math.vec2(v[0], v[2])
    speed = vt.norm()
    keep = 0.0
    if speed > 0:
        keep = ti.max(0.0, 1.0 - friction * normal_impulse_per_mass / speed)
    return vec3(v[0] * keep, v[1], v[2] * keep)


@ti.data_oriented
class Ground:
    """E = k/2 d^2 per node with penetration d = max(height - y, 0)."""

    name = "ground"

    def __init__(self, body, inertia):
        self.body = body
        self.dt = inertia.dt
        self.enabled = ti.field(ti.i32, ())
        self.height = ti.field(float, ())
        self.stiffness = ti.field(float, ())
        self.friction = ti.field(float, ())

    def configure(self, enabled: bool, height: float, stiffness: float, friction: float) -> None:
        self.enabled[None] = int(enabled)
        self.height[None] = height
        self.stiffness[None] = stiffness
        self.friction[None] = friction

    @ti.func
    def penetration(self, i):
        return ti.max(self.height[None] - self.body.x[i][1], 0.0)

    @ti.func
    def penalty(self, i):
        k = 0.0
        if self.enabled[None] != 0:
            if self.body.x[i][1] < self.height[None]:
                dt = self.dt[None]
                k = self.stiffness[None] * GROUND_PENALTY * self.body.mass[i] / (dt * dt)
        return k

    @ti.func
    def energy(self, i):
        d = self.penetration(i)
        return 0.5 * self.penalty(i) * d * d

    @ti.func
    def gradient(self, i):
        return vec3(0.0, -self.penalty(i) * self.penetration(i), 0.0)

    @ti.func
    def block(self, i):
        K = mat3(0.0)
        K[1, 1] = self.penalty(i)
        return K

    @ti.func
    def product(self, i, v):
        return vec3(0.0, self.penalty(i) * v[1], 0.0)

    @ti.func
    def finish_velocity(self, i, v):
        out = v
        k = self.penalty(i)
        if k > 0:
            out = coulomb_friction(v, k * self.penetration(i) * self.dt[None] / self.body.mass[i], self.friction[None])
        return out
