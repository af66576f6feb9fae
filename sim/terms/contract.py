"""The contract every term of the incremental potential keeps. Backward Euler's step minimises

    E(x) = sum_i [inertia_i + node terms_i](x_i) + sum_t f_t V_t Psi_t(F_t) + sum_q stencil terms_q(x_q)

and the solver (sim.solver) sees the terms only through this contract: sim.solver.system sums
their device functions, sim.solver.newton calls their host hooks. The registry
(sim.terms.registry) lists every term with its scene keys; the World (sim.world) builds the terms
a scene asks for and hands them to the solver, which imports none.

Device functions (ti.func), by stencil:

    node terms (one free node i; node-local, so block(i) is the term's whole Hessian at i)
        energy(i) -> float, gradient(i) -> vec3, block(i) -> mat3, product(i, v) -> vec3 (= block(i) v)
        optional  max_step(i, dx) -> float   the largest fraction of dx_i the line search may take
                                             at node i (a barrier keeps its iterates feasible)
                  finish_velocity(i, v) -> vec3   after the step, on v_{n+1} (record lagged data)
    tet terms (per tet, weighted by f_t V_t): summed into the body's tet law, whose docstring
        gives their functions (sim.terms.elastic.law)
    stencil terms (a few nodes each, such as a contact pair's node and triangle)
        count (field ()), stencil (vector field of 4 node ids), stencils (host [P, 4]), capacity,
        assemble_slots(), gather(i), block(i), pair_product(q, v0, v1, v2, v3),
        product_slots(vecs), energy_block(blk), n_blocks(), max_step_block(blk, dx)
        (sim.terms.contact.pieces is the one there is)

The inertia term (sim.terms.inertia) is the integrator's own: besides a node term's functions it
predicts x~ = x_n + dt v_n + dt^2 g and holds the step's dt and gravity.

Host hooks (Term's defaults do nothing), in the order they are called:

    configure(settings, scale)     when a World is built: the term's settings (the dataclass its
                                   registry entry names) and the run's scales (RunScale)
    substeps(n, time, dt) -> int   before a step: how many parts it must be solved in for the term
                                   to stay resolved (a fast collider)
    begin_step(time, dt, n)        after the prediction, x = x~: pose moving shapes, clamp the
                                   prediction, find the step's pairs
    topology_changed(topology)     after node splitting (a Topology)
    meet_chips(chips)              before the rigid chips move (sim.fracture.chips)
    snapshot() -> dict, restore(state)   the lagged data a resumed run needs (sim.world.checkpoint)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NODE, TET, STENCIL = "node", "tet", "stencil"


@dataclass(frozen=True)
class RunScale:
    """The scales of a run that terms size themselves by."""

    length: float  # m: the mean rest edge length of the mesh, h
    youngs_modulus: float = 0.0  # Pa: the stiffest material's E


@dataclass(frozen=True)
class Topology:
    """What a term may read of the body's topology after node splitting (numpy)."""

    graph: object  # sim.model.graph.EdgeGraph of the rest mesh
    tets: np.ndarray  # [m, 4] current node ids (after splitting)
    rest_tets: np.ndarray  # [m, 4] node ids of the rest mesh
    face_separated: np.ndarray  # [faces] bool
    n_nodes: int


class Term:
    """Base of every term: its host hooks, each doing nothing (module docstring)."""

    name = ""

    def configure(self, settings, scale: RunScale) -> None:
        pass

    def substeps(self, n_nodes: int, time: float, dt: float) -> int:
        return 1

    def begin_step(self, time: float, dt: float, n_nodes: int) -> None:
        pass

    def topology_changed(self, topology: Topology) -> None:
        pass

    def meet_chips(self, chips) -> None:
        pass

    def snapshot(self) -> dict:
        return {}

    def restore(self, state: dict) -> None:
        pass
