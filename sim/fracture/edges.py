"""Edge fracture on the device: the load on each edge, the break test, degradation f_e.

- Two tets are glued by the three edges of the face they share, and a face separates when its
  three edges are broken (sim.fracture.topology). So an edge breaks when a face it bounds is pulled apart:
  its load is the largest normal traction t_f = n_f^T sigma n_f (Cauchy stress of a tet, n_f the
  current unit normal) over the faces that contain it, in its tets, each divided by the face's
  relative strength c_f (1 for an isotropic material; for a fibrous one it falls from 1 for a face
  across the fibres to strength_across / strength for a face along them, sim.model.strength).
  An intact edge breaks, permanently, when its load exceeds its strength s_k. (The edge normal
  stress n_k^T sigma n_k would break the edges along the pull, which bound faces parallel to the
  pull: those faces then separate, a crack along the pull; and a material weak across its
  fibres would split across them.)
- With the `principal` load rule, a tet's relative tractions are scaled by sigma_1 / max_f t_f
  (sigma_1 its largest principal stress, capped at PRINCIPAL_CAP times, only where both are
  positive): its faces are the only planes it can open on, and none lies exactly across an
  arbitrary pull, so the faces' rule alone breaks a lattice pulled along a body diagonal at 1.5
  times its strength; scaled, its best-aligned face carries the stress a plane across the pull
  would, and the same faces break as before, at the strength.
- The edge normal stress sigma_k = n_k^T sigma n_k (n_k the current unit direction of edge k)
  is what degradation weighs edges by (below).
- Degradation (Mandal et al. 2022 suppl. eq. 18): f_e = sum_intact |sigma_k| / sum_all |sigma_k| over the tet's six
  edges, evaluated when one of its edges breaks and never allowed to grow back; held fixed within
  a Newton solve, so forces stay conservative. It scales the matrix (the isotropic term). The
  fibres degrade on their own: f_fibre = sum_intact c_k / sum_all c_k with c_k = cos^2 of the
  angle between edge k and the tet's fibre (rest space), the intact share of its fibre-aligned
  bonds. A tet whose bonds across the fibres broke thus keeps its fibres: it resists stretching
  along them, not opening or sliding across them, so strands of fibre pull apart along the
  grain instead of staying glued by the scalar f_e.
- A tet fails when its degradation falls to `fail_below`, or when, already damaged, it is
  stretched beyond `fail_stretch` (largest principal stretch). A failed tet's faces come loose
  (sim.fracture.topology), unless that would cut off a crumb (a piece of at most a lattice cell), which
  stays on the piece it is best attached to (a material's `debris` share lets some fly):
  without this, tets
  hanging on an edge nothing stretches - the edge a crack runs along - would glue separated
  pieces together and stretch into long spikes. The damage was in its bonds to its neighbours,
  not inside it, so a failed tet gets its full stiffness back around its current shape
  (harden_debris) instead of staying four unconnected nodes, and it no longer loads the edges it
  shares with its neighbours. The World takes the loose ones, chips of debris, out of the
  implicit solve and moves them as rigid bodies (sim.fracture.chips)."""
import numpy as np
import taichi as ti

from fissure.sim import fem
from fissure.sim.model.body import Body, fill_leading, leading
from fissure.sim.model.graph import LOCAL_EDGES, OUTWARD_FACES, EdgeGraph
from fissure.sim.reduce import BLOCK, block_bounds, n_blocks, serial_sum

INTACT, BROKEN, JUST_BROKEN = 0, 1, 2  # an edge's state
# a tet's: sound; failed (since the last harden_debris: its faces come loose); hardened (a chip
# of debris with its stiffness back, or limp if it was crushed)
TET_SOUND, TET_FAILED, TET_HARDENED = 0, 1, 2
# the two local faces (opposite vertex f) that contain local edge e: those opposite its other vertices
EDGE_FACES = tuple(tuple(v for v in range(4) if v not in pair) for pair in LOCAL_EDGES.tolist())
FACE_VERTICES = tuple(tuple(int(v) for v in face) for face in OUTWARD_FACES)
# the largest scaling of the principal load rule: the best of a sound tet's four face normals lies
# within 54.7 degrees (a regular tet's) of any direction, cos^2 = 1/3
PRINCIPAL_CAP = 3.0


@ti.data_oriented
class EdgeFracture:
    def __init__(self, body: Body, law, edge_capacity: int):
        k, m = int(edge_capacity), body.tet_capacity
        self.body = body
        self.law = law  # the tet law (sim.terms.elastic.law) whose stress loads the edges
        self.edge_capacity = k
        self.n_edges = 0
        self.strength = ti.field(float, k)
        self.state = ti.field(ti.i32, k)  # INTACT / BROKEN / JUST_BROKEN (this step)
        self.stress = ti.field(float, k)  # load: the largest relative face traction (Pa)
        self.slot_stress = ti.field(float, 6 * m)  # per tet-edge normal stress, slot t*6 + e
        self.slot_load = ti.field(float, 6 * m)  # per tet-edge load (face tractions), slot t*6 + e
        self.face_scale = ti.field(float, 4 * m)  # relative strength c_f of tet face 4t + f
        self.tet_edges = ti.Vector.field(6, ti.i32, m)
        self.slot_fibre = ti.field(float, 6 * m)  # cos^2(edge, fibre) per tet edge (0: no fibre)
        self.edge_offsets = ti.field(ti.i32, k + 1)
        self.edge_slots = ti.field(ti.i32, 6 * m)
        self.partial = ti.field(ti.i32, n_blocks(max(k, m)))
        self.tet_stretch = ti.field(float, m)  # largest principal stretch at the last stress pass
        self.tet_failed = ti.field(ti.i32, m)  # TET_SOUND / TET_FAILED / TET_HARDENED
        self.tet_load = ti.field(float, m)  # mean load of a tet's intact edges (smooth_loads)
        self.tet_intact = ti.field(ti.i32, m)
        self.smoothed = ti.field(float, k)
        self.smoothing_passes = 0  # set_nonlocal_length
        self.principal_rule = ti.field(ti.i32, ())  # the load rule: 0 faces, 1 principal (set_load_rule)

    def load(self, graph: EdgeGraph, strength: np.ndarray, slot_fibre: np.ndarray | None = None,
             face_scale: np.ndarray | None = None) -> None:
        """Edges of a fresh mesh, all intact, with their strengths, (per tet edge, slot 6t + e)
        the squared cosine between the edge and the tet's fibre, and (per tet face, 4t + f) the
        relative face strength (default 1)."""
        if graph.n_edges > self.edge_capacity or graph.n_tets > self.body.tet_capacity:
            raise ValueError("edge graph does not fit the fracture buffers")
        self.n_edges = graph.n_edges
        fill = fill_leading
        fill(self.strength, strength)
        fill(self.tet_edges, graph.tet_edges, np.int32)
        fill(self.slot_fibre, np.zeros(6 * graph.n_tets) if slot_fibre is None else slot_fibre)
        fill(self.face_scale, np.ones(4 * graph.n_tets) if face_scale is None else face_scale)
        offsets = np.full(self.edge_capacity + 1, graph.edge_tets.offsets[-1], dtype=np.int32)
        offsets[: graph.n_edges + 1] = graph.edge_tets.offsets
        self.edge_offsets.from_numpy(offsets)
        fill(self.edge_slots, graph.edge_tets.items, np.int32)
        self.state.fill(INTACT)
        self.tet_failed.fill(0)

    @ti.kernel
    def compute_stress(self, m: ti.i32, n_edges: ti.i32):
        """Per tet edge the normal stress n^T sigma n (slot_stress) and the load (slot_load, the
        larger relative traction of the tet's two faces that contain the edge); per edge the
        load, max over its tets."""
        for t in range(m):
            T = self.body.tets[t]
            x = ti.static(self.body.x)
            F = fem.deformation_gradient(x[T[0]], x[T[1]], x[T[2]], x[T[3]], self.body.Binv[t])
            sigma = fem.cauchy_stress(F, self.law.pk1(t, F))
            _lo, _mid, hi = fem.sym3_eigenvalues(F.transpose() @ F)
            self.tet_stretch[t] = ti.sqrt(ti.max(hi, 0.0))
            traction = ti.Vector([0.0, 0.0, 0.0, 0.0])
            most = -1e30
            for f in ti.static(range(4)):
                a, b, c = FACE_VERTICES[f]
                n = (x[T[b]] - x[T[a]]).cross(x[T[c]] - x[T[a]])
                n = n / ti.max(n.norm(), 1e-30)
                normal = n.dot(sigma @ n)
                most = ti.max(most, normal)
                traction[f] = normal / self.face_scale[4 * t + f]
            if self.principal_rule[None] != 0 and most > 0:
                _lo, _mid, sigma_1 = fem.sym3_eigenvalues(sigma)
                traction *= ti.min(ti.max(sigma_1 / most, 1.0), PRINCIPAL_CAP)
            for e in ti.static(range(6)):
                d = x[T[LOCAL_EDGES[e][1]]] - x[T[LOCAL_EDGES[e][0]]]
                nrm = d / ti.max(d.norm(), 1e-20)
                s = nrm.dot(sigma @ nrm)
                load = ti.max(traction[EDGE_FACES[e][0]], traction[EDGE_FACES[e][1]])
                if self.tet_failed[t] != TET_SOUND:
                    s = -1e30  # loose debris does not load the edges of the pieces it left
                    load = -1e30
                self.slot_stress[6 * t + e] = s
                self.slot_load[6 * t + e] = load
        for k in range(n_edges):
            s = -1e30
            for j in range(self.edge_offsets[k], self.edge_offsets[k + 1]):
                s = ti.max(s, self.slot_load[self.edge_slots[j]])
            self.stress[k] = s

    def set_load_rule(self, rule: str) -> None:
        """`faces` or `principal` (FractureSettings.load_rule)."""
        self.principal_rule[None] = int(rule == "principal")

    def set_nonlocal_length(self, length: float, edge_length: float) -> None:
        """Average each edge's load over about `length` of the intact edges around it before the
        break test (0: the edge's own load). The smoothing is `passes` rounds of averaging with
        the edges of the tets around each edge, a diffusion whose reach grows as edge_length
        sqrt(passes), so passes = round((length / edge_length)^2) keeps it about `length` at any
        resolution: a crack starting at a stress singularity (a clamp's edge, a notch) starts at
        a load that converges as the mesh is refined, instead of the load of the one element at
        the singularity, which rises with every refinement."""
        self.smoothing_passes = int(round((length / edge_length) ** 2)) if length > 0 else 0

    @ti.kernel
    def smooth_loads(self, m: ti.i32, n_edges: ti.i32):
        """One averaging pass (set_nonlocal_length): per tet the mean load of its intact loaded
        edges, then per intact edge the mean of its tets' means."""
        for t in range(m):
            total, count = 0.0, 0
            for e in ti.static(range(6)):
                k = self.tet_edges[t][e]
                if self.state[k] == INTACT and self.stress[k] > -1e29:
                    total += self.stress[k]
                    count += 1
            self.tet_intact[t] = count
            self.tet_load[t] = total / ti.max(count, 1)
        for k in range(n_edges):
            s = self.stress[k]
            if self.state[k] == INTACT:
                total, count = 0.0, 0
                for j in range(self.edge_offsets[k], self.edge_offsets[k + 1]):
                    t = self.edge_slots[j] // 6
                    if self.tet_intact[t] > 0:
                        total += self.tet_load[t]
                        count += 1
                if count > 0:
                    s = total / count
            self.smoothed[k] = s
        for k in range(n_edges):
            self.stress[k] = self.smoothed[k]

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
        return serial_sum(self.partial, nb)

    @ti.kernel
    def degrade(self, m: ti.i32):
        """Mandal et al. 2022 suppl. eq. 18 for every tet that has a just-broken edge (monotone: min with old f)."""
        for t in range(m):
            if self.tet_failed[t] != TET_SOUND:
                continue
            ids = self.tet_edges[t]
            touched = 0
            intact = 0.0
            total = 0.0
            fibre_intact = 0.0
            fibre_total = 0.0
            n_intact = 0
            for e in ti.static(range(6)):
                st = self.state[ids[e]]
                a = ti.abs(self.slot_stress[6 * t + e])
                c = self.slot_fibre[6 * t + e]
                total += a
                fibre_total += c
                if st == INTACT:
                    intact += a
                    fibre_intact += c
                    n_intact += 1
                if st == JUST_BROKEN:
                    touched = 1
            if touched:
                f = n_intact / 6.0  # unstressed tet: fall back to the intact fraction
                if total > 0:
                    f = intact / total
                if n_intact == 0:
                    f = 0.0
                f_fibre = f
                if fibre_total > 0:
                    f_fibre = fibre_intact / fibre_total
                self.body.degradation[t] = ti.min(self.body.degradation[t], f)
                self.body.fibre_degradation[t] = ti.min(self.body.fibre_degradation[t], f_fibre)

    @ti.kernel
    def mark_failures(self, m: ti.i32, fail_below: float, fail_stretch: float) -> ti.i32:
        """Flag tets that have failed since the last call (module docstring); returns how many."""
        nb = (m + BLOCK - 1) // BLOCK
        for blk in range(nb):
            lo, hi = block_bounds(blk, m)
            count = 0
            for t in range(lo, hi):
                f = self.body.degradation[t]
                if self.tet_failed[t] == TET_SOUND and (f <= fail_below or (f < 1.0 and self.tet_stretch[t] > fail_stretch)):
                    self.tet_failed[t] = TET_FAILED
                    count += 1
            self.partial[blk] = count
        return serial_sum(self.partial, nb)

    @ti.kernel
    def harden_debris(self, m: ti.i32):
        """Newly failed (and by now loose) tets: full stiffness around the current shape; crushed
        or inverted ones (less than a fifth of their rest volume) stay limp."""
        for t in range(m):
            if self.tet_failed[t] == TET_FAILED:
                T = self.body.tets[t]
                x = ti.static(self.body.x)
                Ds = fem.deformation_gradient(x[T[0]], x[T[1]], x[T[2]], x[T[3]], ti.Matrix.identity(float, 3))
                vol = Ds.determinant() / 6.0
                if vol > 0.2 * self.body.rest_volume[t]:
                    self.body.Binv[t] = Ds.inverse()
                    self.body.rest_volume[t] = vol
                    self.body.degradation[t] = 1.0
                    self.body.fibre_degradation[t] = 1.0
                else:
                    self.body.degradation[t] = 0.0
                    self.body.fibre_degradation[t] = 0.0
                self.tet_failed[t] = TET_HARDENED

    def snapshot(self) -> dict:
        """Edge states and failed tets (sim.world.checkpoint); strengths are the scene's, drawn again."""
        return {"state": leading(self.state, self.n_edges), "tet_failed": leading(self.tet_failed, self.body.n_tets)}

    def restore(self, state: dict) -> None:
        fill_leading(self.state, state["state"], np.int32)
        fill_leading(self.tet_failed, state["tet_failed"], np.int32)

    def hardened_mask(self) -> np.ndarray:
        """Per tet: whether it failed and has been hardened (harden_debris)."""
        return self.tet_failed.to_numpy()[: self.body.n_tets] == TET_HARDENED

    def failed_mask(self) -> np.ndarray:
        return self.tet_failed.to_numpy()[: self.body.n_tets] != TET_SOUND

    def update(self, max_break_fraction: float = 1.0) -> int:
        """One fracture pass after a converged step; returns the number of new breaks. With
        max_break_fraction < 1 only that share of the overloaded edges (at least one) breaks,
        the most overloaded (stress / strength) first; the rest get another chance next step,
        after the stress has redistributed."""
        m = self.body.n_tets
        self.compute_stress(m, self.n_edges)
        for _ in range(self.smoothing_passes):
            self.smooth_loads(m, self.n_edges)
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
