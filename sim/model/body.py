"""Device state of a tet body: nodes (positions, velocities, lumped masses, boundary conditions),
tets (current vertex ids, elastic rest shape, degradation) and the node->tet CSR used to gather
per-tet vectors into nodes. Material parameters belong to the energy terms (sim.terms).

Capacities are preallocated: nodes for node splitting (at most 4 nodes per tet), tets and CSR
entries for the largest mesh the buffers will hold. The active counts are runtime values, so one
set of buffers (and one compiled kernel each) serves any mesh that fits (see sim.world.pool). The
node->tet CSR always has exactly 4 entries per tet: a split changes only offsets and node count."""
from __future__ import annotations

import numpy as np
import taichi as ti

from fissure.sim.model.constraints import FIXED, FREE, KINEMATIC, RIGID
from fissure.sim.model.graph import csr_from_pairs, padded_offsets

__all__ = ["FIXED", "FREE", "KINEMATIC", "RIGID", "Body", "fill_leading", "leading", "lumped_masses"]


@ti.data_oriented
class Body:
    def __init__(self, tet_capacity: int, node_capacity: int):
        self.tet_capacity = int(tet_capacity)
        self.node_capacity = int(node_capacity)
        self.n_tets = 0
        self.n_nodes = 0
        nc, m = self.node_capacity, self.tet_capacity
        self.x = ti.Vector.field(3, float, nc)  # positions
        self.x_prev = ti.Vector.field(3, float, nc)  # positions at the start of the step
        self.v = ti.Vector.field(3, float, nc)
        self.a = ti.Vector.field(3, float, nc)  # accelerations (the Newmark integrator's; sim.terms.inertia)
        self.rest = ti.Vector.field(3, float, nc)  # rest positions (copied on split)
        self.mass = ti.field(float, nc)
        self.bc = ti.field(ti.i32, nc)  # FREE / FIXED / KINEMATIC / RIGID
        self.bc_velocity = ti.Vector.field(3, float, nc)
        self.bc_angular_velocity = ti.Vector.field(3, float, nc)  # rad/s, kinematic nodes turn about
        self.bc_pivot = ti.Vector.field(3, float, nc)  # ... the axis through this point at t = 0
        self.bc_until = ti.field(float, nc)  # kinematic nodes are released after this time
        self.tets = ti.Vector.field(4, ti.i32, m)
        self.Binv = ti.Matrix.field(3, 3, float, m)  # Dm^-1
        self.rest_volume = ti.field(float, m)
        self.degradation = ti.field(float, m)  # f_e of Mandal et al. 2022 suppl. eq. 18, in [0, 1]
        self.fibre_degradation = ti.field(float, m)  # the same for the fibres (sim.fracture.edges)
        self.node_offsets = ti.field(ti.i32, nc + 1)
        self.node_slots = ti.field(ti.i32, 4 * m)  # slot = tet * 4 + local vertex

    # -- host <-> device ----------------------------------------------------------------------
    def upload_mesh(self, X: np.ndarray, T: np.ndarray, density: np.ndarray):
        """Rest state of a fresh mesh: positions = rest, zero velocity, lumped masses rho V / 4."""
        n = len(X)
        if n > self.node_capacity or len(T) > self.tet_capacity:
            raise ValueError("mesh does not fit the body's capacity")
        X = np.asarray(X, dtype=np.float64)
        T = np.asarray(T, dtype=np.int32)
        self.n_tets = len(T)
        Dm = np.stack([X[T[:, 1]] - X[T[:, 0]], X[T[:, 2]] - X[T[:, 0]], X[T[:, 3]] - X[T[:, 0]]], axis=2)
        vol = np.linalg.det(Dm) / 6.0
        self.n_nodes = n
        self._set_nodes(self.x, X)
        self._set_nodes(self.x_prev, X)
        self._set_nodes(self.rest, X)
        self._set_nodes(self.v, np.zeros_like(X))
        self._set_nodes(self.a, np.zeros_like(X))
        self._set_tets(self.Binv, np.linalg.inv(Dm))
        self._set_tets(self.rest_volume, vol)
        self.set_degradation(np.ones(len(T)))
        self.set_topology(T, n)
        self.set_masses(lumped_masses(T, vol * np.asarray(density), n))
        self.set_bc(np.zeros(n, np.int32), np.zeros((n, 3)), np.full(n, np.inf))

    def _set_nodes(self, field, values: np.ndarray):
        fill_leading(field, values)

    def _set_node_scalars(self, field, values: np.ndarray, dtype):
        fill_leading(field, values, dtype)

    def _set_tets(self, field, values: np.ndarray):
        fill_leading(field, values, np.int32 if field.dtype == ti.i32 else np.float64)

    def set_degradation(self, f: np.ndarray, fibre: np.ndarray | None = None):
        """Per-tet f_e (and the fibres' f_e, by default the same) from the host (tests, restarts)."""
        self._set_tets(self.degradation, f)
        self._set_tets(self.fibre_degradation, f if fibre is None else fibre)

    def set_topology(self, T: np.ndarray, n_nodes: int):
        """Current tet vertex ids and the node->tet CSR (after a mesh load or a node split)."""
        self.n_nodes = int(n_nodes)
        T = np.asarray(T, dtype=np.int32)
        fill_leading(self.tets, T, np.int32)
        csr = csr_from_pairs(T.reshape(-1), np.arange(4 * len(T), dtype=np.int32), self.n_nodes)
        self.node_offsets.from_numpy(padded_offsets(csr, self.node_capacity))
        fill_leading(self.node_slots, csr.items, np.int32)

    def set_masses(self, mass: np.ndarray):
        self._set_node_scalars(self.mass, mass, np.float64)

    def set_bc(self, kind: np.ndarray, velocity: np.ndarray, until: np.ndarray,
               angular_velocity: np.ndarray | None = None, pivot: np.ndarray | None = None):
        """Per-node boundary conditions: a kinematic node with rest position X is at
        pivot + velocity t + R(angular_velocity t) (X - pivot) until `until` (sim.terms.inertia);
        no angular velocity (the default): it translates only."""
        self._set_node_scalars(self.bc, kind, np.int32)
        self._set_nodes(self.bc_velocity, velocity)
        self._set_node_scalars(self.bc_until, until, np.float64)
        still = np.zeros((len(kind), 3))
        self._set_nodes(self.bc_angular_velocity, still if angular_velocity is None else angular_velocity)
        self._set_nodes(self.bc_pivot, still if pivot is None else pivot)

    def set_kinds(self, kind: np.ndarray):
        """The nodes' boundary-condition kinds alone (FREE, FIXED, ...): a redistribution round holds
        the nodes it does not solve for (sim.world)."""
        self._set_node_scalars(self.bc, kind, np.int32)

    def set_held_velocities(self, velocity: np.ndarray):
        """The kinematic nodes' prescribed velocities (a path's, step by step: sim.world)."""
        self._set_nodes(self.bc_velocity, velocity)

    def set_positions(self, x: np.ndarray):
        self._set_nodes(self.x, x)

    def set_velocities(self, v: np.ndarray):
        self._set_nodes(self.v, v)

    def set_accelerations(self, a: np.ndarray):
        self._set_nodes(self.a, a)

    # what a node split copies from the parent node (sim.world): its rest position and constraint
    SPLIT_COPIES = ("rest", "bc", "bc_velocity", "bc_until", "bc_angular_velocity", "bc_pivot")

    def nodes_numpy(self, keys=None) -> dict:
        """The node arrays (all, or those named in `keys`), float64 but for bc."""
        n = self.n_nodes
        fields = {"x": self.x, "v": self.v, "a": self.a, "rest": self.rest, "mass": self.mass, "bc": self.bc,
                  "bc_velocity": self.bc_velocity, "bc_until": self.bc_until,
                  "bc_angular_velocity": self.bc_angular_velocity, "bc_pivot": self.bc_pivot}
        out = {}
        for key in fields if keys is None else keys:
            a = fields[key].to_numpy()[:n]
            out[key] = a if key == "bc" else a.astype(np.float64)
        return out

    def set_nodes_numpy(self, nodes: dict):
        """Inverse of nodes_numpy (after a node split changed the node count)."""
        self.n_nodes = len(nodes["x"])
        self._set_nodes(self.x, nodes["x"])
        self._set_nodes(self.x_prev, nodes["x"])
        self._set_nodes(self.v, nodes["v"])
        self._set_nodes(self.a, nodes["a"] if "a" in nodes else np.zeros_like(nodes["v"]))
        self._set_nodes(self.rest, nodes["rest"])
        self.set_masses(nodes["mass"])
        self.set_bc(nodes["bc"], nodes["bc_velocity"], nodes["bc_until"], nodes["bc_angular_velocity"], nodes["bc_pivot"])

    # -- checkpoints (sim.world.checkpoint) ------------------------------------------------------------
    NODE_STATE = ("x", "v", "a", "rest", "mass", "bc", "bc_velocity", "bc_until", "bc_angular_velocity", "bc_pivot")
    TET_STATE = ("Binv", "rest_volume", "degradation", "fibre_degradation")

    def snapshot(self) -> dict:
        """Everything a step reads of the body (x_prev is set at the start of every step)."""
        out = {name: leading(getattr(self, name), self.n_nodes) for name in self.NODE_STATE}
        out.update({name: leading(getattr(self, name), self.n_tets) for name in self.TET_STATE})
        out["tets"] = self.tets_numpy()
        return out

    def restore(self, state: dict) -> None:
        self.n_tets = len(state["tets"])
        self.set_topology(state["tets"], len(state["x"]))
        if "a" not in state:  # (a checkpoint from before the Newmark integrator: backward Euler's)
            state = {**state, "a": np.zeros_like(state["v"])}
        for name in self.NODE_STATE + self.TET_STATE:
            fill_leading(getattr(self, name), state[name], state[name].dtype)

    def tets_numpy(self) -> np.ndarray:
        return self.tets.to_numpy()[: self.n_tets]

    def degradation_numpy(self) -> np.ndarray:
        return self.degradation.to_numpy()[: self.n_tets].astype(np.float64)


def fill_leading(field, values, dtype=np.float64, rest=0) -> None:
    """Copy values into the leading rows of a capacity-sized field (the rest `rest`)."""
    values = np.asarray(values, dtype=dtype)
    buf = np.full(field.shape + values.shape[1:], rest, dtype=dtype)
    buf[: len(values)] = values
    field.from_numpy(buf)


def leading(field, n: int) -> np.ndarray:
    """The first n rows of a capacity-sized field, in its own dtype (fill_leading's inverse)."""
    return field.to_numpy()[:n]


def lumped_masses(T: np.ndarray, tet_mass: np.ndarray, n_nodes: int) -> np.ndarray:
    """Each tet gives a quarter of its mass to each of its vertices (summed in a fixed order)."""
    return np.bincount(np.asarray(T).reshape(-1), weights=np.repeat(tet_mass / 4.0, 4), minlength=n_nodes)
