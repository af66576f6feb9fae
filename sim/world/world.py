"""A fracturing tet world: the small user API over the body, its terms, the integrator, edge
fracture and topology (docs/architecture.md follows one step through it).

    world = World(mesh, materials, constraints, settings, seed=..., terms={"ground": GroundSettings()})
    world.step()             # one implicit step + fracture pass + node splitting
    world.frame_state()      # positions, surface, fragments (numpy) for export"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fissure.sim.errors import BlowUp, SimInputError
from fissure.sim.fracture import limp, topology
from fissure.sim.fracture.chips import loose_chips
from fissure.sim.fracture.settings import FractureSettings
from fissure.sim.model.body import FREE, Body, lumped_masses
from fissure.sim.model.constraints import Constraint, constrained_nodes, tet_anchor
from fissure.sim.model.graph import EdgeGraph
from fissure.sim.model.impurity import tet_stiffness
from fissure.sim.model.material import Material, law_terms, per_tet, wave_modulus
from fissure.sim.model.mesh import TetMesh
from fissure.sim.model.strength import edge_strengths, face_strength_scale, slot_fibre_alignment
from fissure.sim.phases import clock
from fissure.sim.solver import SolverSettings
from fissure.sim.state import nested, subset
from fissure.sim.terms import registry
from fissure.sim.terms.contract import RunScale, Term, Topology
from fissure.sim.world import measures, pool, rounds
from fissure.sim.world.frame import FrameState, TetState

# a tet holding an elastic energy density above this many times the stiffest P-wave modulus
# (lam + 2 mu, plus the fibres') is strained by several hundred per cent: the solve has blown up
# (a tet law's energy grows without bound under inversion or a degenerate rest shape), and the
# speed guard (SolverSettings.max_speed) need not notice, as a tangled tet can sit still
BLOW_UP_ENERGY_DENSITY = 10.0
# the random stream (of the run's seed) that draws which would-be crumbs may come loose ("de")
CRUMB_STREAM = 0x6465

__all__ = ["BLOW_UP_ENERGY_DENSITY", "Constraint", "FractureSettings", "FrameState", "TetState", "World"]


@dataclass(frozen=True)
class _SplitStart:
    """The topology a separation is decided from and split (World.separate_faces)."""

    tets: np.ndarray
    n_nodes: int
    nodes: dict  # Body.SPLIT_COPIES of its nodes
    face_separated: np.ndarray


class World:
    def __init__(self, mesh: TetMesh, materials: list[Material], constraints: list[Constraint],
                 settings: SolverSettings, fracture: FractureSettings = FractureSettings(), seed: int = 0,
                 initial_velocity: np.ndarray | None = None, terms: dict | None = None):
        """`terms`: the settings of the node and stencil terms by registry name
        (sim.terms.registry: "ground", "colliders", "pieces", ...); a term not given has its
        defaults, and one its settings leave out (no colliders, no contact between pieces) is
        not compiled in."""
        self.mesh = mesh
        self.constraints = list(constraints)
        self.settings = settings
        self.fracture_settings = fracture
        self.term_settings = registry.scene_terms(terms)
        material_rates = any(m.rayleigh_alpha > 0 for m in materials)
        if material_rates and "mass_damping" not in self.term_settings:
            self.term_settings["mass_damping"] = registry.DampingSettings()  # (the materials' rates alone)
        self.ground = self.term_settings["ground"]  # the rigid chips meet it too
        self.graph = EdgeGraph.from_tets(mesh.T, mesh.n_vertices)
        arrays = self._material_arrays(materials)
        self.device = pool.lease(self, mesh.n_tets, self.graph.n_edges, law_terms(materials), tuple(self.term_settings))
        self.body = self.device.body
        self.body.upload_mesh(mesh.X, mesh.T, arrays["density"])
        self.device.law.load(arrays)
        self.plastic = self.device.plastic
        self.plastic.load(arrays)
        self.tet_mass = arrays["density"] * mesh.volumes()
        self.energy_density_limit = BLOW_UP_ENERGY_DENSITY * float(wave_modulus(arrays).max())
        kind, vel, until, omega, pivot = constrained_nodes(mesh.X, constraints)
        self.body.set_bc(kind, vel, until, omega, pivot)
        if initial_velocity is not None:
            v = np.where((kind == FREE)[:, None], initial_velocity, 0.0)
            self.body.set_velocities(v)
        if settings.integrator == "newmark":  # a_0 of a body at rest shape: gravity's alone
            self.body.set_accelerations(np.where((kind == FREE)[:, None], np.asarray(settings.gravity, float), 0.0))
        lengths = np.linalg.norm(mesh.X[self.graph.edges[:, 1]] - mesh.X[self.graph.edges[:, 0]], axis=1)
        self.mean_edge_length = float(lengths.mean())
        self.solver = self.device.solver
        self.solver.configure(settings, self.mean_edge_length)
        self.terms = self.device.terms
        scale = RunScale(self.mean_edge_length, max(m.E for m in materials))
        if settings.quasi_static:
            self.solver.make_quasi_static(scale.youngs_modulus)
        for name, term in self.terms.items():
            term.configure(self.term_settings[name], scale)
        if material_rates:  # (the term is there: made above for the rates)
            rates = np.array([m.rayleigh_alpha for m in materials])[mesh.tet_material]
            self.terms["mass_damping"].set_material_rates(rates, self.tet_mass)
        self.fracture = self.device.fracture
        strength = edge_strengths(mesh, self.graph, materials, seed, fracture.random_graph)
        self.fracture.load(self.graph, strength, slot_fibre_alignment(mesh), face_strength_scale(mesh, materials))
        self.fracture.set_nonlocal_length(fracture.nonlocal_length, self.mean_edge_length)
        self.fracture.set_load_rule(fracture.load_rule)
        self.chips = self.device.chips
        self.chips.reset()
        self.is_chip = np.zeros(mesh.n_tets, dtype=bool)
        self.links = topology.CornerLinks.build(mesh.T, self.graph)
        self.face_separated = np.zeros(self.graph.n_faces, dtype=bool)
        self.face_kept = np.zeros(self.graph.n_faces, dtype=bool)  # glued although broken (topology.keep_attached)
        self._step_start = None  # with separation_per_step: the topology this step's separations are decided from
        debris = np.array([m.debris for m in materials])[mesh.tet_material]
        self.may_come_loose = np.random.default_rng([seed, CRUMB_STREAM]).random(mesh.n_tets) < debris
        self.time = 0.0
        self.step_index = 0
        self.broken_edges = 0
        self.redistribution_solves = 0  # steps solved again after their breaks (sim.world.rounds)
        self.splits = 0
        self.separated_at = None  # (step, time) after which the largest piece has < 95 % of the tets
        self._followers = None  # sim.fracture.limp.LimpFollowers of the current tets (None: find again)
        self._topology_changed()
        self.constraint_work = np.zeros(len(self.constraints))  # J done on the body so far, per constraint
        self._constraint_power = None  # W per constraint at the last step's end (None: not yet known)
        self.rest_energy = self._energies(self.body.nodes_numpy(("x", "v", "mass")))  # at t = 0

    def _material_arrays(self, materials: list[Material]) -> dict:
        """The per-tet arrays of the materials (sim.model.material.per_tet), their moduli scaled
        by the impurities' stiffness; every tet of a material with fibres must have a direction."""
        mesh = self.mesh
        arrays = per_tet(materials, mesh.tet_material, mesh.tet_fibre)
        if mesh.impurity:
            stiff = tet_stiffness(mesh.n_tets, mesh.centroids(), mesh.impurity)
            for name in registry.tet_moduli(materials[0]):
                arrays[name] = arrays[name] * stiff
        needs_fibre = np.array([m.needs_fibres for m in materials])
        unset = needs_fibre[mesh.tet_material] & ~(np.linalg.norm(arrays["fibre"], axis=1) > 0)
        if unset.any():
            mid = int(mesh.tet_material[np.argmax(unset)])
            raise SimInputError(f"material {mid} has fibres (fibre_stiffness > 0 or strength_across) but "
                                f"{int(unset.sum())} of its tets have no fibre direction")
        return arrays

    # -- state between steps (sim.world.checkpoint) ----------------------------------------------
    SCALARS = ("time", "step_index", "broken_edges", "splits")
    MASKS = ("is_chip", "face_separated", "face_kept")

    def _parts(self):
        # the body first: the others' counts (nodes, tets) are the body's
        return (("body", self.body), ("fracture", self.fracture), ("chips", self.chips), ("plastic", self.plastic),
                ("solver", self.solver))

    def snapshot(self) -> dict:
        """Everything the next step reads or writes (flat, sim.state)."""
        state = {name: getattr(self, name) for name in self.SCALARS}
        state["separated_at"] = np.asarray(self.separated_at if self.separated_at else (), dtype=np.float64)
        state.update({name: getattr(self, name) for name in self.MASKS})
        state["constraint_work"] = self.constraint_work
        state["constraint_power"] = np.asarray(() if self._constraint_power is None else self._constraint_power)
        for prefix, part in self._parts():
            state.update(nested(prefix, part.snapshot()))
        return state

    def restore(self, state: dict) -> None:
        """Back to a snapshot of a World built from the same scene."""
        for prefix, part in self._parts():
            part.restore(subset(state, prefix))
        self.time = float(state["time"])
        for name in ("step_index", "broken_edges", "splits"):
            setattr(self, name, int(state[name]))
        sep = state["separated_at"]
        self.separated_at = (int(sep[0]), float(sep[1])) if sep.size else None
        for name in self.MASKS:
            setattr(self, name, np.array(state[name], dtype=bool))
        self.constraint_work = np.array(state.get("constraint_work", np.zeros(len(self.constraints))), dtype=np.float64)
        power = np.asarray(state.get("constraint_power", ()), dtype=np.float64)
        self._constraint_power = power if power.size else None
        self._topology_changed()

    def close(self) -> None:
        """Give the device buffers back to the pool (also happens when the World is collected)."""
        self.device.owner = None

    @property
    def n_nodes(self) -> int:
        return self.body.n_nodes

    def step(self):
        self._step_start = None
        if self.constraints and self._constraint_power is None:
            self._constraint_power = self._powers()
        if any(c.path for c in self.constraints):
            self._follow_paths()
        stats = self.solver.step(self.time, self.step_index)
        self.check_energy(self.step_index, self.time + self.settings.dt)
        st = self.settings
        if self.plastic.active:
            with clock.phase("plasticity"):
                self.plastic.flow(self.body.n_tets, st.dt)
        with clock.phase("chips"):
            self._chips_step()
        self.time += st.dt
        self.step_index += 1
        fs = self.fracture_settings
        if fs.enabled:
            new = rounds.break_and_redistribute(self, fs)
            self.broken_edges += new
            if new:
                self.solver.dissipate_next_step()
            with clock.phase("fracture"):
                failed = self.fracture.mark_failures(self.body.n_tets, fs.fail_below, fs.fail_stretch)
            if new or failed:
                self.separate_faces()
            if failed:
                with clock.phase("chips"):
                    self.fracture.harden_debris(self.body.n_tets)
                    if fs.rigid_debris:
                        self._make_chips_rigid()
                self._followers = None
            self._carry_limp_nodes()
        if self.constraints:
            power = self._powers()
            self.constraint_work += 0.5 * (self._constraint_power + power) * st.dt
            self._constraint_power = power
        return stats

    def measures(self) -> dict:
        """Now: each constraint's reaction and work, the energies (with the work done on the body
        and what it has lost: `dissipated`) and the momenta (sim.world.measures)."""
        nodes, forces = self._held_state()
        gravity = self.settings.gravity
        energy = self._energies(nodes)
        work = float(self.constraint_work.sum())
        if "loads" in self.terms:
            work += self.terms["loads"].work(nodes["x"], nodes["rest"])
        mechanical = sum(energy.values()) - sum(self.rest_energy.values())
        energy.update({"work": work, "dissipated": work - mechanical})
        return {"constraints": measures.constraint_loads(self.constraints, self.time, nodes, forces, gravity,
                                                         self.constraint_work),
                "energy": energy, "momentum": measures.momenta(nodes)}

    def _held_state(self) -> tuple[dict, np.ndarray]:
        """The nodes' state and the tet terms' gradient at every node (sim.world.measures)."""
        n, m = self.body.n_nodes, self.body.n_tets
        nodes = self.body.nodes_numpy(("x", "v", "rest", "mass", "bc"))
        forces = np.zeros((n, 3))
        self.solver.system.tet_forces(n, m, forces)
        if "loads" in self.terms:  # a load on a held node is the constraint's to hold too
            applied = self.terms["loads"].host_force
            forces[: len(applied)] -= applied
        return nodes, forces

    def _energies(self, nodes: dict) -> dict:
        return measures.energies(nodes, self.solver.system.elastic_energy(self.body.n_tets), self.settings.gravity)

    def _powers(self) -> np.ndarray:
        """W per constraint now; exactly 0 without a kinematic constraint still holding nodes (a
        fixed node does not move), so the read-back is skipped then (every step: the hot path)."""
        moving = any(c.type == "kinematic" and c.until > self.time - self.settings.dt for c in self.constraints)
        if not moving:
            return np.zeros(len(self.constraints))
        return measures.constraint_powers(self.constraints, self.time, *self._held_state(), self.settings.gravity)

    def _follow_paths(self) -> None:
        """The nodes a path holds move over this step at the velocity that takes them from its
        displacement now to its displacement at the step's end (sim.model.constraints); once
        their time is up they keep the last (and leave with it)."""
        nodes = self.body.nodes_numpy(("rest", "bc", "bc_velocity"))
        owner = measures.constraint_of_nodes(nodes["rest"], nodes["bc"], self.constraints)
        velocity = nodes["bc_velocity"]
        for k, c in enumerate(self.constraints):
            if c.path and self.time < c.until:
                velocity[owner == k] = c.velocity_over(self.time, self.settings.dt)
        self.body.set_held_velocities(velocity)

    def _carry_limp_nodes(self) -> None:
        """The free nodes only limp tets hold move with the nodes of their tets that something
        holds (sim.fracture.limp); found again after every change of the tets or their nodes."""
        if self._followers is None:
            nodes = self.body.nodes_numpy(("bc", "rest"))
            self._followers = limp.limp_followers(self.body.tets_numpy(), self.body.degradation_numpy(), nodes["bc"],
                                                  nodes["rest"])
        if self._followers.empty:
            return
        state = self.body.nodes_numpy(("x", "v"))
        limp.carry(self._followers, state["x"], state["v"])
        self.body.set_positions(state["x"])
        self.body.set_velocities(state["v"])

    def _chips_step(self) -> None:
        """The rigid chips move after the solve, meeting the ground and what the terms show them
        (the pieces their corners were paired with at the step's start: Term.meet_chips)."""
        if not self.chips.n_chips:
            return
        for term in self.terms.values():
            term.meet_chips(self.chips)
        self.chips.step(self.settings.dt, self.settings.gravity, self.ground)

    def check_energy(self, step: int, time: float) -> None:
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
        self.separate_faces()

    def _make_chips_rigid(self):
        """Hardened loose tets (sim.fracture.edges.harden_debris) become rigid chips (sim.fracture.chips)."""
        hardened = self.fracture.hardened_mask() & (self.body.degradation_numpy() == 1.0)
        bc = self.body.bc.to_numpy()[: self.body.n_nodes]
        new = loose_chips(self.body.tets_numpy(), bc, np.flatnonzero(hardened & ~self.is_chip))
        if new.size:
            self.chips.add(new)
            self.is_chip[new] = True
            self.solver.topology_changed()

    def separate_faces(self) -> np.ndarray | None:
        """Separate the faces whose edges broke, splitting nodes; returns the parent of each new
        node (new nodes are numbered after the old ones), or None when the topology did not
        change. Each call decides from the separation so far (faces never re-glue), or, with
        `separation_per_step`, every call of a step from the topology the step started with: the
        redistribution rounds open a step's crack piecemeal, and then a crumb may keep any face
        the whole step opened, as if they had all broken at once (the parents are then nodes of
        the step's start)."""
        with clock.phase("topology"):
            return self._separate_faces_now()

    def _separate_faces_now(self) -> np.ndarray | None:
        per_step = self.fracture_settings.separation_per_step
        start = (self._step_start if per_step else None) or self._topology_now()
        if per_step:
            self._step_start = start
        sep = topology.separated_faces(self.graph, self.fracture.broken_mask(), self.fracture.failed_mask())
        self.face_kept, released = topology.keep_attached(
            self.graph, sep, start.face_separated, self.may_come_loose,
            *tet_anchor(start.tets, start.nodes))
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
        nodes["bc"][topology.nodes_only_in(T_new, released, n_new)] = FREE  # the constraint let go of these crumbs
        T_cur = self.body.tets_numpy() if per_step else start.tets  # (start is now unless per step)
        bc_cur = self.body.bc.to_numpy()[: self.body.n_nodes] if per_step else start.nodes["bc"]
        if np.array_equal(T_new, T_cur) and np.array_equal(nodes["bc"], bc_cur):
            return None
        for key, a in self.body.nodes_numpy(("x", "v", "a")).items():
            nodes[key] = topology.node_states_after_split(T_new, T_cur, np.concatenate([a[: start.n_nodes], a[parent]]), a, per_step)
        if n_new > self.body.node_capacity:
            raise RuntimeError("node capacity exceeded by splitting")  # cannot happen: <= 4 per tet
        same_count = n_new == self.body.n_nodes
        self.body.set_topology(T_new, n_new)
        nodes["mass"] = lumped_masses(T_new, self.tet_mass, n_new)
        self.body.set_nodes_numpy(nodes)
        if same_count:  # (a new node count rebuilds the aggregates anyway: CoarseSpace.stale)
            self.solver.topology_changed()  # a round glued again and split elsewhere, or a crumb was let go
        self.splits += 1
        self._topology_changed()
        return parent

    def _topology_now(self) -> _SplitStart:
        return _SplitStart(self.body.tets_numpy(), self.body.n_nodes, self.body.nodes_numpy(Body.SPLIT_COPIES),
                         self.face_separated.copy())

    def _topology_changed(self) -> None:
        """Tell the terms the topology after node splitting (contact between pieces looks for
        pairs on its surface); the limp nodes are found again."""
        self._followers = None
        listening = [t for t in self.terms.values()
                     if type(t).topology_changed is not Term.topology_changed and getattr(t, "wants_topology", True)]
        if not listening:  # (the tets' read-back is for them: most scenes have none)
            return
        now = Topology(self.graph, self.body.tets_numpy(), self.mesh.T, self.face_separated, self.body.n_nodes)
        for term in listening:
            term.topology_changed(now)

    def tet_state(self) -> TetState:
        """The tets now, with their damage (broken share of their edges), degradation, plastic flow
        and fibre."""
        nodes = self.body.nodes_numpy(("x", "v"))
        m = self.body.n_tets
        broken = self.fracture.broken_mask()[self.graph.tet_edges]
        active = self.plastic.active
        flow = self.plastic.alpha.to_numpy()[:m].astype(np.float64) if active else np.zeros(m)
        strain = self.plastic.plastic_strain.to_numpy()[:m].astype(np.float64) if active else np.zeros(m)
        fibre = self.mesh.tet_fibre if self.mesh.tet_fibre is not None else np.zeros((m, 3))
        return TetState(
            time=self.time, positions=nodes["x"], velocities=nodes["v"], tets=self.body.tets_numpy(),
            fragment=topology.fragments(self.graph, self.face_separated), material=self.mesh.tet_material,
            damage=broken.mean(axis=1), degradation=self.body.degradation_numpy(), plastic_flow=flow,
            plastic_strain=strain, fibre=np.asarray(fibre, dtype=np.float64), chip=self.is_chip.copy(),
            stress=self.tet_stresses())

    def tet_stresses(self) -> np.ndarray:
        """[m, 3, 3] each tet's Cauchy stress now (Pa)."""
        out = np.zeros((self.body.n_tets, 3, 3))
        self.solver.system.tet_stresses(self.body.n_tets, out)
        return out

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
            triangle_tet=surf.tet, tets=T_cur, rest_tets=self.mesh.T,
        )

