"""Mass-proportional (Rayleigh) damping, a node term of the implicit solve (sim.terms.contract), at
the scene's rate ([damping] mass) plus each node's materials' rayleigh_alpha:

    D(x) = sum_i alpha m_i / (2 dt) |x_i - x_i^n|^2

Its gradient alpha m_i (x_i - x_i^n) / dt = alpha m_i v_i^{n+1} is the viscous force -alpha M v
of a Rayleigh damping matrix C = alpha M, taken implicitly at the step's end velocity (as the
LDEM damps its lattice, C = D_f M: Kosteski et al. 2024 eq. 11). A body moving freely at v_n
then keeps v_{n+1} = v_n / (1 + alpha dt) of it per step, and one falling settles at
g / alpha. It damps every motion of a node, rigid ones too (air drag, not material damping);
backward Euler's own numerical damping comes on top. Rigid chips of debris move outside the
solve and are not damped."""
import numpy as np
import taichi as ti

from fissure.sim.model.body import fill_leading
from fissure.sim.terms.contract import Term


@ti.data_oriented
class MassDamping(Term):
    name = "mass_damping"

    def __init__(self, body, inertia):
        self.body = body
        self.dt = inertia.dt
        self.rate = ti.field(float, ())  # alpha, 1/s
        self.node_rate = ti.field(float, body.node_capacity)  # the materials' alpha at each node, 1/s
        self.tet_rate = self.tet_mass = None

    def configure(self, settings, scale) -> None:
        """`settings`: sim.terms.registry.DampingSettings."""
        self.rate[None] = settings.mass
        self.tet_rate = self.tet_mass = None
        self.node_rate.fill(0.0)

    def set_material_rates(self, tet_rate: np.ndarray, tet_mass: np.ndarray) -> None:
        """Each tet's material rayleigh_alpha and mass: a node's rate is their mass-weighted mean
        over its tets (found again after node splitting: topology_changed)."""
        self.tet_rate = np.asarray(tet_rate, dtype=np.float64)
        self.tet_mass = np.asarray(tet_mass, dtype=np.float64)

    @property
    def wants_topology(self) -> bool:
        """Only materials' rates are found again after splits (sim.world reads the tets back for it)."""
        return self.tet_rate is not None

    def topology_changed(self, topology) -> None:
        if self.tet_rate is None:
            return
        n = topology.n_nodes
        weighted, mass = np.zeros(n), np.zeros(n)
        for k in range(4):
            np.add.at(weighted, topology.tets[:, k], self.tet_mass * self.tet_rate)
            np.add.at(mass, topology.tets[:, k], self.tet_mass)
        fill_leading(self.node_rate, np.divide(weighted, mass, out=np.zeros(n), where=mass > 0))

    @ti.func
    def weight(self, i):
        return (self.rate[None] + self.node_rate[i]) * self.body.mass[i] / self.dt[None]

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
