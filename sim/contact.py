"""Ground plane contact as a penalty inside the implicit solve (conservative, so the line search
sees it), plus Coulomb friction applied to the velocity after each step.

Per node the penalty stiffness is k_i = stiffness * GROUND_PENALTY * m_i / dt^2: with the default
stiffness 1 a node resting on the ground sinks g dt^2 / 100 (0.25 um at dt = 5 ms)."""
import taichi as ti

GROUND_PENALTY = 100.0


@ti.func
def ground_stiffness(mass, dt, stiffness):
    return stiffness * GROUND_PENALTY * mass / (dt * dt)


@ti.func
def ground_penetration(y, height):
    return ti.max(height - y, 0.0)


@ti.func
def ground_energy(y, height, k):
    """E = k/2 d^2 with penetration d = max(height - y, 0)."""
    d = ground_penetration(y, height)
    return 0.5 * k * d * d


@ti.func
def coulomb_friction(v, normal_impulse_per_mass, friction):
    """Remove up to friction * |normal impulse| / m of the tangential (x, z) velocity."""
    vt = ti.math.vec2(v[0], v[2])
    speed = vt.norm()
    keep = 0.0
    if speed > 0:
        keep = ti.max(0.0, 1.0 - friction * normal_impulse_per_mass / speed)
    return ti.math.vec3(v[0] * keep, v[1], v[2] * keep)
