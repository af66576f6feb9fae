"""A fracturing tet world: the small user API over body, integrator, edge fracture and topology.

    world = World(mesh, materials, constraints, settings, seed=...)
    world.step()             # one implicit step + fracture pass + node splitting
    world.frame_state()      # positions, surface, fragments (numpy) for export"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.collision.host_pairs import PieceSurface
from sim.errors import BlowUp, SimInputError
from sim.fracture import topology
from sim.fracture.chips import loose_chips
from sim.model.body import FIXED, FREE, KINEMATIC, Body, fill_leading, leading, lumped_masses
from sim.model.graph import EdgeGraph
from sim.model.impurity import tet_stiffness
from sim.model.material import Material, law_terms, per_tet
from sim.model.mesh import TetMesh
from sim.model.strength import edge_strengths, face_strength_scale, slot_fibre_alignment
from sim.solver import SolverSettings
from sim.world import pool

# a tet holding an elastic energy density above this many times the stiffest P-wave modulus
# (lam + 2 mu, plus the fibres') is strained by several hundred per cent: the solve has blown up
# (a tet law's energy grows without bound under inversion or a degenerate rest shape), and the
# speed guard (SolverSettings.max_speed) need not notice, as a tangled tet can sit still
BLOW_UP_ENERGY_DENSITY = 10.0
DEBRIS_STREAM = 0x6465  # the random stream (of the run's seed) that draws which tets may come loose


@dataclass(frozen=True)
class Constraint:
    """Nodes whose rest position lies in [region_min, region_max] are fixed, or move rigidly
    until time `until` (then released): a node with rest position X is at
    pivot + velocity t + R(angular_velocity t) (X - pivot), R the rotation by |angular_velocity| t
    about angular_velocity (right-handed)."""

    kind: str  # "fixed" | "kinematic"
    region_min: tuple
    region_max: tuple
    velocity: tuple = (0.0, 0.0, 0.0)
    until: float = float("inf")
    angular_velocity: tuple = (0.0, 0.0, 0.0)  # rad/s
    pivot: tuple | None = None  # a point of the axis at t = 0; None: the centre of the region

    def pivot_point(self) -> np.ndarray:
        if self.pivot is not None:
            return np.asarray(self.pivot, dtype=np.float64)
        return 0.5 * (np.asarray(self.region_min, dtype=np.float64) + np.asarray(self.region_max, dtype=np.float64))


@dataclass(frozen=True)
class FractureSettings:
    enabled: bool = True
    max_break_fraction: float = 1.0
    fail_below: float = 0.05  # a tet whose degradation f_e falls to this has failed (sim.fracture.edges)
    fail_stretch: float = 1.5  # a damaged tet stretched further than this has failed
    rigid_debris: bool = True  # loose failed tets fly as rigid bodies outside the solve (sim.fracture.chips)
    random_graph: bool = True  # impurities set the density of weak edges, not a uniform weakening (sim.model.strength)
    redistribution_rounds: int = 0  # a step whose edges broke is solved again, up to this many times (World.step)
    nonlocal_length: float = 0.0  # m: the edge loads are averaged over about this length (EdgeFracture.set_nonlocal_length)
    separation_per_step: bool = False  # decide a step's separation from its starting topology (World._separate_faces)


def _only_in(T: np.ndarray, tets: np.ndarray, n_nodes: int) -> np.ndarray:
    """Per node: whether every tet that uses it is one of `tets` (a mask)."""
    uses = np.bincount(T.reshape(-1), minlength=n_nodes)
    inside = np.bincount(T.reshape(-1), weights=np.repeat(tets, 4).astype(np.float64), minlength=n_nodes)
    return (uses > 0) & (inside == uses)


def _node_states(T_new: np.ndarray, T_cur: np.ndarray, by_parent: np.ndarray, now: np.ndarray, merge: bool) -> np.ndarray:
    """A node's state (x or v) after a split: its parent's, and where `merge` (faces may have
    re-glued, joining nodes) the mean over its corners of their nodes' states now."""
    if not merge:
        return by_parent
    new, cur = T_new.reshape(-1), T_cur.reshape(-1)
    corners = np.bincount(new, minlength=len(by_parent)).astype(np.float64)
    used = corners > 0
    out = by_parent.copy()
    for c in range(3):
        out[used, c] = (np.bincount(new, weights=now[cur, c], minlength=len(by_parent)) / np.maximum(corners, 1))[used]
    return out


@dataclass(frozen=True)
class _Topology:
    """The topology a separation is decided from and split (World._separate_faces)."""

    tets: np.ndarray
    n_nodes: int
    nodes: dict  # Body.SPLIT_COPIES of its nodes
    face_separated: np.ndarray


@dataclass
class FrameState:
    """What an exporter needs of one instant (all numpy, current node numbering)."""

    time: float
    positions: np.ndarray  # [n, 3]
    rest: np.ndarray  # [n, 3]
    velocities: np.ndarray  # [n, 3]
    masses: np.ndarray  # [n]
    triangles: np.ndarray  # [K, 3] node ids
    crack: np.ndarray  # [K] bool
    triangle_fragment: np.ndarray  # [K]
    triangle_material: np.ndarray  # [K] material id of the tet each triangle bounds
    tet_fragment: np.ndarray  # [m]
    n_fragments: int
    broken_edges: int
    plastic_tets: int = 0  # tets that have flowed plastically so far


def constrained_nodes(X: np.ndarray, constraints: list[Constraint]):
    """Per-node bc kind, prescribed velocity, release time, angular velocity and pivot (later
    constraints win): Body.set_bc's arguments."""
    n = len(X)
    kind = np.full(n, FREE, np.int32)
    vel, omega, pivot = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    until = np.full(n, np.inf)
    for c in constraints:
        inside = np.all((X >= np.asarray(c.region_min)) & (X <= np.asarray(c.region_max)), axis=1)
        moving = c.kind == "kinematic"
        kind[inside] = KINEMATIC if moving else FIXED
        vel[inside] = c.velocity if moving else 0.0
        until[inside] = c.until if moving else np.inf
        turning = moving and any(c.angular_velocity)
        omega[inside] = c.angular_velocity if turning else 0.0
        pivot[inside] = c.pivot_point() if turning else 0.0  # a translation has none
    return kind, vel, until, omega, pivot


class World:
    def __init__(self, mesh: TetMesh, materials: list[Material], constraints: list[Constraint],
                 settings: SolverSettings, fracture: FractureSettings = FractureSettings(), seed: int = 0,
                 initial_velocity: np.ndarray | None = None, colliders=(), piece_contact: bool = False,
                 piece_friction: float = 0.0, piece_self_contact: bool = False):
        self.mesh = mesh
        self.piece_self_contact = piece_self_contact  # contact across cracks within a piece (sim.collision.host_pairs)
        self.settings = settings
        self.fracture_settings = fracture
        self.graph = EdgeGraph.from_tets(mesh.T, mesh.n_vertices)
        arrays = per_tet(materials, mesh.tet_material, mesh.tet_fibre)
        if mesh.impurity:
            stiff = tet_stiffness(mesh.n_tets, mesh.centroids(), mesh.impurity)
            for key in ("mu", "lam", "fibre_k"):
                arrays[key] = arrays[key] * stiff
        needs_fibre = np.array([m.needs_fibres for m in materials])
        unset = needs_fibre[mesh.tet_material] & ~(np.linalg.norm(arrays["fibre"], axis=1) > 0)
        if unset.any():
            mid = int(mesh.tet_material[np.argmax(unset)])
            raise SimInputError(f"material {mid} has fibres (fibre_stiffness > 0 or strength_across) but "
                                f"{int(unset.sum())} of its tets have no fibre direction")
        colliders = list(colliders)
        self.device = pool.lease(self, mesh.n_tets, self.graph.n_edges, law_terms(materials), colliders=bool(colliders),
                                 pieces=piece_contact)
        self.body = self.device.body
        self.body.upload_mesh(mesh.X, mesh.T, arrays["density"])
        self.device.law.load(arrays)
        self.plastic = self.device.plastic
        self.plastic.load(arrays)
        self.tet_mass = arrays["density"] * mesh.volumes()
        self.energy_density_limit = BLOW_UP_ENERGY_DENSITY * float((arrays["lam"] + 2 * arrays["mu"] + arrays["fibre_k"]).max())
        kind, vel, until, omega, pivot = constrained_nodes(mesh.X, constraints)
        self.body.set_bc(kind, vel, until, omega, pivot)
        if initial_velocity is not None:
            v = np.where((kind == FREE)[:, None], initial_velocity, 0.0)
            self.body.set_velocities(v)
        lengths = np.linalg.norm(mesh.X[self.graph.edges[:, 1]] - mesh.X[self.graph.edges[:, 0]], axis=1)
        self.mean_edge_length = float(lengths.mean())
        self.solver = self.device.solver
        self.solver.configure(settings, self.mean_edge_length)
        if colliders:
            self.solver.colliders.load(colliders, self.mean_edge_length, max(m.E for m in materials))
        if piece_contact:
            self.solver.pieces.configure(self.mean_edge_length, max(m.E for m in materials), piece_friction)
        self.fracture = self.device.fracture
        strength = edge_strengths(mesh, self.graph, materials, seed, fracture.random_graph)
        self.fracture.load(self.graph, strength, slot_fibre_alignment(mesh), face_strength_scale(mesh, materials))
        self.fracture.set_nonlocal_length(fracture.nonlocal_length, self.mean_edge_length)
        self.chips = self.device.chips
        self.chips.reset()
        self.is_chip = np.zeros(mesh.n_tets, dtype=bool)
        self.links = topology.CornerLinks.build(mesh.T, self.graph)
        self.face_separated = np.zeros(self.graph.n_faces, dtype=bool)
        self.face_kept = np.zeros(self.graph.n_faces, dtype=bool)  # glued although broken (topology.keep_attached)
        self._step_start = None  # with separation_per_step: the topology this step's separations are decided from
        debris = np.array([m.debris for m in materials])[mesh.tet_material]
        self.may_come_loose = np.random.default_rng([seed, DEBRIS_STREAM]).random(mesh.n_tets) < debris
        self.time = 0.0
        self.step_index = 0
        self.broken_edges = 0
        self.redistribution_solves = 0  # steps solved again after their breaks (World._break_and_redistribute)
        self.splits = 0
        self.separated_at = None  # (step, time) after which the largest piece has < 95 % of the tets
        self._update_piece_surface()

    def close(self) -> None:
        """Give the device buffers back to the pool (also happens when the World is collected)."""
        self.device.owner = None

    @property
    def n_nodes(self) -> int:
        return self.body.n_nodes

    def step(self):
        self._step_start = None
        stats = self.solver.step(self.time, self.step_index)
        self._check_energy(self.step_index, self.time + self.settings.dt)
        st = self.settings
        if self.plastic.active:
            self.plastic.flow(self.body.n_tets, st.dt)
        self._chips_step()
        self.time += st.dt
        self.step_index += 1
        fs = self.fracture_settings
        if fs.enabled:
            new = self._break_and_redistribute(fs)
            self.broken_edges += new
            failed = self.fracture.mark_failures(self.body.n_tets, fs.fail_below, fs.fail_stretch)
            if new or failed:
                self._separate_faces()
            if failed:
                self.fracture.harden_debris(self.body.n_tets)
                if fs.rigid_debris:
                    self._make_chips_rigid()
        return stats

    def _chips_step(self) -> None:
        """The rigid chips move after the solve, meeting the ground and the pieces they were
        paired with at the step's start (sim.fracture.chips)."""
        if not self.chips.n_chips:
            return
        st, pieces = self.settings, self.solver.pieces
        if pieces is not None:  # (without, no plane is ever set)
            self.chips.clear_planes()
        if pieces is not None and pieces.count[None]:
            pieces.chip_corner_planes(self.chips.has_plane, self.chips.plane_normal, self.chips.plane_gap,
                                      self.chips.plane_velocity)
        self.chips.step(st.dt, st.gravity, st.ground, st.ground_height, st.friction,
                        pieces.friction if pieces is not None else 0.0)

    def _break_and_redistribute(self, fs: FractureSettings) -> int:
        """Break the overloaded edges; while some broke, solve the step again with their tets
        weakened and break again, up to `redistribution_rounds` times. The load the broken edges
        shed reaches their neighbours within the step (stress waves cross the body in a small
        fraction of dt), so a crack runs on from its first break in the step that started it
        instead of waiting for the next step's load, by which time edges everywhere have passed
        their strength: without the rounds a slowly pulled bar's damage spreads along its length
        when the load per step is comparable to the strengths' scatter. Returns the new breaks."""
        new = last = self.fracture.update(fs.max_break_fraction)
        start = None
        for _ in range(fs.redistribution_rounds):
            if not last:
                break
            if start is None:  # x_n and x~ of the step, which every round solves for again
                n = self.body.n_nodes
                start = (leading(self.body.x_prev, n), leading(self.solver.inertia.x_tilde, n))
            parent = self._separate_faces()  # the crack opens between rounds, as a crack
            if parent is not None:  # the split reset x_prev to x; the new nodes take their parents' x_n, x~
                carried = tuple(np.concatenate([a, a[parent]]) for a in start)
                if not fs.separation_per_step:  # parents are nodes of the last topology, not the step's start
                    start = carried
                for field, a in zip((self.body.x_prev, self.solver.inertia.x_tilde), carried):
                    fill_leading(field, a, a.dtype)
            step = self.step_index - 1
            self.solver.redo(step)
            self._check_energy(step, self.time)
            last = self.fracture.update(fs.max_break_fraction)
            new += last
            self.redistribution_solves += 1
        return new

    def _check_energy(self, step: int, time: float) -> None:
        """Stop with where and when if a tet's elastic energy density passes the limit."""
        if not self.solver.peak_energy_density() > self.energy_density_limit:
            return
        t = self.solver.densest_tet()
        where = self.body.x.to_numpy()[self.body.tets_numpy()[t]].mean(axis=0)
        raise BlowUp(f"step {step} (t = {time:.4f} s): tet {t} at "
                     f"({where[0]:.3g}, {where[1]:.3g}, {where[2]:.3g}) m holds an elastic energy density above "
                     f"{self.energy_density_limit:.3g} J/m^3 ({BLOW_UP_ENERGY_DENSITY:g} times the stiffest P-wave modulus)")

    def cut(self, edges: np.ndarray) -> None:
        """Break these edges now (a scripted cut, a notch): their tets degrade (Mandal et al. 2022
        suppl. eq. 18 at the current stress) and faces with three broken edges separate."""
        self._step_start = None
        before = int(self.fracture.broken_mask().sum())
        self.fracture.set_broken(edges)
        self.fracture.compute_stress(self.body.n_tets, self.fracture.n_edges)
        self.fracture.degrade(self.body.n_tets)
        self.broken_edges += int(self.fracture.broken_mask().sum()) - before
        self._separate_faces()

    def _make_chips_rigid(self):
        """Hardened loose tets (sim.fracture.edges.harden_debris) become rigid chips (sim.fracture.chips)."""
        hardened = (self.fracture.tet_failed.to_numpy()[: self.body.n_tets] == 2) & (self.body.degradation_numpy() == 1.0)
        bc = self.body.bc.to_numpy()[: self.body.n_nodes]
        new = loose_chips(self.body.tets_numpy(), bc, np.flatnonzero(hardened & ~self.is_chip))
        if new.size:
            self.chips.add(new)
            self.is_chip[new] = True
            self.solver.topology_changed()

    def _separate_faces(self) -> np.ndarray | None:
        """Separate the faces whose edges broke, splitting nodes; returns the parent of each new
        node (new nodes are numbered after the old ones), or None when the topology did not
        change. Each call decides from the separation so far (faces never re-glue), or, with
        `separation_per_step`, every call of a step from the topology the step started with: the
        redistribution rounds open a step's crack piecemeal, and then a crumb may keep any face
        the whole step opened, as if they had all broken at once (the parents are then nodes of
        the step's start)."""
        per_step = self.fracture_settings.separation_per_step
        start = (self._step_start if per_step else None) or self._topology_now()
        if per_step:
            self._step_start = start
        sep = topology.separated_faces(self.graph, self.fracture.broken_mask(), self.fracture.failed_mask())
        self.face_kept, released = topology.keep_attached(
            self.graph, sep, start.face_separated, self.may_come_loose,
            *self._tet_anchor(start.tets, start.nodes))
        sep &= ~self.face_kept
        if np.array_equal(sep, self.face_separated) and not released.any():
            return None
        newly = sep & ~start.face_separated
        if self.separated_at is None and np.bincount(topology.fragments(self.graph, sep)).max() < 0.95 * self.mesh.n_tets:
            self.separated_at = (self.step_index, self.time)
        T_new, parent = topology.split_nodes(start.tets, start.n_nodes, self.mesh.T, self.graph.node_tets,
                                             self.links, sep, np.unique(self.graph.faces[newly]))
        self.face_separated = sep
        nodes = {key: np.concatenate([a, a[parent]]) for key, a in start.nodes.items()}
        n_new = len(nodes["rest"])
        nodes["bc"][_only_in(T_new, released, n_new)] = FREE  # the constraint let go of these crumbs
        T_cur = self.body.tets_numpy() if per_step else start.tets  # (start is now unless per step)
        bc_cur = self.body.bc.to_numpy()[: self.body.n_nodes] if per_step else start.nodes["bc"]
        if np.array_equal(T_new, T_cur) and np.array_equal(nodes["bc"], bc_cur):
            return None
        for key, a in self.body.nodes_numpy(("x", "v")).items():
            nodes[key] = _node_states(T_new, T_cur, np.concatenate([a[: start.n_nodes], a[parent]]), a, per_step)
        if n_new > self.body.node_capacity:
            raise RuntimeError("node capacity exceeded by splitting")  # cannot happen: <= 4 per tet
        same_count = n_new == self.body.n_nodes
        self.body.set_topology(T_new, n_new)
        nodes["mass"] = lumped_masses(T_new, self.tet_mass, n_new)
        self.body.set_nodes_numpy(nodes)
        if same_count:  # (a new node count rebuilds the aggregates anyway: CoarseSpace.stale)
            self.solver.topology_changed()  # a round glued again and split elsewhere, or a crumb was let go
        self.splits += 1
        self._update_piece_surface()
        return parent

    def _topology_now(self) -> "_Topology":
        return _Topology(self.body.tets_numpy(), self.body.n_nodes, self.body.nodes_numpy(Body.SPLIT_COPIES),
                         self.face_separated.copy())

    def _update_piece_surface(self) -> None:
        """The surface that contact between pieces looks for pairs on (after every split)."""
        if self.solver.pieces is None:
            return
        T_cur = self.body.tets_numpy()
        tet_piece = topology.fragments(self.graph, self.face_separated)
        surf = topology.surface(self.graph, T_cur, self.face_separated)
        node_piece = np.zeros(self.body.n_nodes, dtype=np.int64)
        node_piece[T_cur.reshape(-1)] = np.repeat(tet_piece, 4)
        if not self.piece_self_contact:
            self.solver.piece_surface = PieceSurface(surf.triangles, tet_piece[surf.tet], node_piece,
                                                     triangle_crack=surf.crack)
            return
        node_site = np.zeros(self.body.n_nodes, dtype=np.int64)
        node_site[T_cur.reshape(-1)] = self.mesh.T.reshape(-1)
        self.solver.piece_surface = PieceSurface(surf.triangles, tet_piece[surf.tet], node_piece, node_site, surf.crack)

    @staticmethod
    def _tet_anchor(T_cur: np.ndarray, nodes: dict) -> tuple[np.ndarray, np.ndarray]:
        """Per tet, which motion holds one of its nodes (-1: none): fixed nodes share one,
        kinematic ones one per prescribed motion (velocity, angular velocity, pivot: what matters
        is whether a crumb would tie together things that move differently); and whether it
        holds three or four of them (a face of the tet is in the constraint's grip)."""
        bc = nodes["bc"]
        held = np.isin(bc, (FIXED, KINEMATIC))
        motion = np.column_stack([bc, nodes["bc_velocity"], nodes["bc_angular_velocity"], nodes["bc_pivot"]])[held]
        _, node_anchor = np.unique(motion, axis=0, return_inverse=True)
        anchor = np.full(len(bc), -1, dtype=np.int64)
        anchor[held] = node_anchor.reshape(-1)
        return anchor[T_cur].max(axis=1), held[T_cur].sum(axis=1) >= 3

    def frame_state(self) -> FrameState:
        nodes = self.body.nodes_numpy()
        T_cur = self.body.tets_numpy()
        tet_frag = topology.fragments(self.graph, self.face_separated)
        surf = topology.surface(self.graph, T_cur, self.face_separated)
        return FrameState(
            time=self.time, positions=nodes["x"], rest=nodes["rest"], velocities=nodes["v"], masses=nodes["mass"],
            triangles=surf.triangles, crack=surf.crack, triangle_fragment=tet_frag[surf.tet],
            triangle_material=self.mesh.tet_material[surf.tet], tet_fragment=tet_frag,
            n_fragments=int(tet_frag.max()) + 1 if len(tet_frag) else 0, broken_edges=self.broken_edges,
            plastic_tets=self.plastic.plastic_tets(self.body.n_tets),
        )

