"""External dead loads, a node term of the implicit solve (sim.terms.contract):

    E_loads(x) = - sum_i f_i . x_i

the potential of constant nodal forces f (sim.terms.load_spec: a traction's on its faces, a point
load's on one node). Its gradient is -f and its Hessian zero, so it changes no Newton matrix. The
forces are put on the mesh's nodes at rest; a node split off later carries none (its parent keeps
the node's whole share), so the total stays what the scene asked for."""
import numpy as np
import taichi as ti

from fissure.sim.model.body import fill_leading
from fissure.sim.terms.contract import Term
from fissure.sim.terms.load_spec import nodal_forces


@ti.data_oriented
class Loads(Term):
    name = "loads"

    def __init__(self, body, inertia):
        self.body = body
        self.force = ti.Vector.field(3, float, body.node_capacity)
        self.host_force = np.zeros((0, 3))

    def configure(self, settings, scale) -> None:
        """`settings`: the scene's Load items."""
        rest = self.body.nodes_numpy(("rest",))["rest"]
        self.host_force = nodal_forces(rest, self.body.tets_numpy(), settings)
        fill_leading(self.force, self.host_force)

    def work(self, x: np.ndarray, rest: np.ndarray) -> float:
        """The work the loads have done: sum_i f_i . (x_i - X_i) (constant forces, exactly)."""
        n = len(self.host_force)
        return float(np.einsum("ij,ij->", self.host_force, x[:n] - rest[:n]))

    @ti.func
    def energy(self, i):
        return -self.force[i].dot(self.body.x[i])

    @ti.func
    def gradient(self, i):
        return -self.force[i]

    @ti.func
    def block(self, i):
        return ti.Matrix.zero(float, 3, 3)

    @ti.func
    def product(self, i, v):
        return ti.Vector.zero(float, 3)
