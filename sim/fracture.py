"""Edge fracture on the device: edge normal stress, the break test, degradation f_e.

- Edge normal stress (DESIGN): sigma_k = n_k^T sigma n_k with the Cauchy stress of a tet and n_k
  the current unit direction of edge k in that tet; an edge's stress is the maximum over its
  incident tets (gathered over the edge->tet-slot CSR).
- An intact edge breaks, permanently, when sigma_k > s_k (its strength).
- Degradation (seed 000 eq. 18): f_e = sum_intact |sigma_k| / sum_all |sigma_k| over the tet's six
  edges, evaluated when one of its edges breaks and never allowed to grow back; held fixed within
  a Newton solve, so forces stay conservative."""
import numpy as np
import taichi as ti

from sim import fem
from sim.body import Body
from sim.graph import LOCAL_EDGES, EdgeGraph
from sim.reduce import BLOCK, block_bounds, n_blocks

INTACT, BROKEN, JUST_BROKEN = 0, 1, 2


@ti.data_oriented
class EdgeFracture:
    def __init__(self, body: Body, edge_capacity: int):
        k, m = int(edge_capacity), body.tet_capacity
        self.body = body
        self.edge_capacity = k
        self.n_edges = 0
        self.strength = ti.field(float, k)
        self.state = ti.field(ti.i32, k)  # INTACT / BROKEN / JUST_BROKEN (this step)
        self.stress = ti.field(float, k)
        self.slot_stress = ti.field(float, 6 * m)  # per tet-edge normal stress, slot t*6 + e
        self.tet_edges = ti.Vector.field(6, ti.i32, m)
        self.edge_offsets = ti.field(ti.i32, k + 1)
        self.edge_slots = ti.field(ti.i32, 6 * m)
        self.partial = ti.field(ti.i32, n_blocks(k))

    def load(self, graph: EdgeGraph, strength: np.ndarray) -> None:
        """Edges of a fresh mesh, all intact, with their strengths."""
        if graph.n_edges > self.edge_capacity or graph.n_tets > self.body.tet_capacity:
            raise ValueError("edge graph does not fit the fracture buffers")
        self.n_edges = graph.n_edges
        fill = self.body._fill
        fill(self.strength, strength)
        fill(self.tet_edges, graph.tet_edges, np.int32)
        offsets = np.full(self.edge_capacity + 1, graph.edge_tets.offsets[-1], dtype=np.int32)
        offsets[: graph.n_edges + 1] = graph.edge_tets.offsets
        self.edge_offsets.from_numpy(offsets)
        fill(self.edge_slots, graph.edge_tets.items, np.int32)
        self.state.fill(INTACT)

    @ti.kernel
    def compute_stress(self, m: ti.i32, n_edges: ti.i32):
        """slot_stress = n^T sigma n per tet edge; stress = max over the edge's tets."""
        for t in range(m):
            T = self.body.tets[t]
            x = ti.static(self.body.x)
            F = fem.deformation_gradient(x[T[0]], x[T[1]], x[T[2]], x[T[3]], self.body.Binv[t])
            sigma = fem.cauchy_stress(F, fem.snh_pk1(F, self.body.mu[t], self.body.lam[t]))
            for e in ti.static(range(6)):
                d = x[T[LOCAL_EDGES[e][1]]] - x[T[LOCAL_EDGES[e][0]]]
                nrm = d / ti.max(d.norm(), 1e-20)
                self.slot_stress[6 * t + e] = nrm.dot(sigma @ nrm)
        for k in range(n_edges):
            s = -1e30
            for j in range(self.edge_offsets[k], self.edge_offsets[k + 1]):
                s = ti.max(s, self.slot_stress[self.edge_slots[j]])
            self.stress[k] = s

    @ti.kernel
    def break_overloaded(self, n_edges: ti.i32) -> ti.i32:
        """Break every intact edge whose stress exceeds its strength; returns how many."""
        nb = (n_edges + BLOCK - 1) // BLOCK
        for blk in range(nb):
            lo, hi = block_bounds(blk, n_edges)
            count = 0
            for k in range(lo, hi):
                if self.state[k] == JUST_BROKEN:
                    self.state[k] = BROKEN
                if self.state[k] == INTACT and self.stress[k] > self.strength[k]:
                    self.state[k] = JUST_BROKEN
                    count += 1
            self.partial[blk] = count
        total = 0
        ti.loop_config(serialize=True)
        for blk in range(nb):
            total += self.partial[blk]
        return total

    @ti.kernel
    def degrade(self, m: ti.i32):
        """Seed 000 eq. 18 for every tet that has a just-broken edge (monotone: min with old f)."""
        for t in range(m):
            ids = self.tet_edges[t]
            touched = 0
            intact = 0.0
            total = 0.0
            n_intact = 0
            for e in ti.static(range(6)):
                st = self.state[ids[e]]
                a = ti.abs(self.slot_stress[6 * t + e])
                total += a
                if st == INTACT:
                    intact += a
                    n_intact += 1
                if st == JUST_BROKEN:
                    touched = 1
            if touched:
                f = n_intact / 6.0  # unstressed tet: fall back to the intact fraction
                if total > 0:
                    f = intact / total
                if n_intact == 0:
                    f = 0.0
                self.body.degradation[t] = ti.min(self.body.degradation[t], f)

    def update(self, max_break_fraction: float = 1.0) -> int:
        """One fracture pass after a converged step; returns the number of new breaks. With
        max_break_fraction < 1 only that share of the overloaded edges (at least one) breaks,
        the most overloaded (stress / strength) first; the rest get another chance next step,
        after the stress has redistributed."""
        m = self.body.n_tets
        self.compute_stress(m, self.n_edges)
        if max_break_fraction >= 1.0:
            new = int(self.break_overloaded(self.n_edges))
        else:
            new = self._break_most_overloaded(max_break_fraction)
        if new:
            self.degrade(m)
        return new

    def _break_most_overloaded(self, fraction: float) -> int:
        state = self.state.to_numpy()
        head = state[: self.n_edges]
        head[head == JUST_BROKEN] = BROKEN
        ratio = self.edge_stress() / self.strength.to_numpy()[: self.n_edges]
        over = np.flatnonzero((head == INTACT) & (ratio > 1.0))
        keep = min(over.size, max(1, int(np.ceil(fraction * over.size))))
        # stable sort: ties go to the lower edge id, deterministically
        head[over[np.argsort(-ratio[over], kind="stable")[:keep]]] = JUST_BROKEN
        self.state.from_numpy(state)
        return keep

    def broken_mask(self) -> np.ndarray:
        return self.state.to_numpy()[: self.n_edges] != INTACT

    def edge_stress(self) -> np.ndarray:
        return self.stress.to_numpy()[: self.n_edges].astype(np.float64)

    def set_broken(self, mask: np.ndarray):
        """Break edges from the host (tests, scripted cuts): they count as just broken, so the next
        degrade() accounts for them."""
        st = self.state.to_numpy()
        mask = np.asarray(mask, dtype=bool)
        head = st[: self.n_edges]
        head[mask & (head == INTACT)] = JUST_BROKEN
        self.state.from_numpy(st)
