"""Mass-proportional (Rayleigh) damping, a node term of the implicit solve (sim.terms.contract):

    D(x) = sum_i alpha m_i / (2 dt) |x_i - x_i^n|^2

Its gradient alpha m_i (x_i - x_i^n) / dt = alpha m_i v_i^{n+1} is the viscous force -alpha M v
of a Rayleigh damping matrix C = alpha M, taken implicitly at the step's end velocity (as the
LDEM damps its lattice, C = D_f M: Kosteski et al. 2024 eq. 11). A body moving freely at v_n
then keeps v_{n+1} = v_n / (1 + alpha dt) of it per step, and one falling settles at
g / alpha. It damps every motion of a node, rigid ones too (air drag, not material damping);
backward Euler's own numerical damping comes on top. Rigid chips of debris move outside the
solve and are not damped."""
import taichi as ti

from fissure.sim.terms.contract import Term


@ti.data_oriented
class MassDamping(Term):
    name = "mass_damping"

    def __init__(self, body, inertia):
        self.body = body
        self.dt = inertia.dt
        self.rate = ti.field(float, ())  # alpha, 1/s

    def configure(self, settings, scale) -> None:
        """`settings`: sim.terms.registry.DampingSettings."""
        self.rate[None] = settings.mass

    @ti.func
    def weight(self, i):
        return self.rate[None] * self.body.mass[i] / self.dt[None]

    @ti.func
    def energy(self, i):
        d = self.body.x[i] - self.body.x_prev[i]
        return 0.5 * self.weight(i) * d.dot(d)

    @ti.func
    def gradient(self, i):
        return self.weight(i) * (self.body.x[i] - self.body.x_prev[i])

    @ti.func
    def block(self, i):
        return self.weight(i) * ti.Matrix.identity(float, 3)

    @ti.func
    def product(self, i, v):
        return self.weight(i) * v
