"""Reusable device buffers. Kernels of a @ti.data_oriented object are compiled for that object's
fields, so every new World would recompile them (seconds each on the CPU). Worlds instead lease a
bundle of buffers big enough for their mesh and built for their terms (the tet law's and the node
and stencil terms a scene needs, sim.terms.registry: what is compiled into the kernels); a bundle
whose World is gone is reused, so a process that builds many small worlds (a test session, a
parameter sweep) compiles each kernel once per set of terms. Capacities are rounded up to powers
of two, at least 8192 tets (a few MB), to make reuse likely: small worlds of one law share one
bundle. Results do not depend on the bundle a world gets."""
from __future__ import annotations

import weakref
from dataclasses import dataclass

from fissure.sim.fracture.chips import RigidChips
from fissure.sim.fracture.edges import EdgeFracture
from fissure.sim.model.body import Body
from fissure.sim.plasticity import PlasticFlow
from fissure.sim.solver.newton import ImplicitEuler
from fissure.sim.terms import registry
from fissure.sim.terms.elastic.law import TetLaw


@dataclass
class DeviceBundle:
    body: Body
    law: TetLaw
    terms: dict  # name -> the node and stencil terms (sim.terms.contract), in registry order
    solver: ImplicitEuler
    fracture: EdgeFracture
    chips: RigidChips
    plastic: PlasticFlow
    edge_capacity: int
    owner: weakref.ref | None = None

    def fits(self, n_tets: int, n_edges: int, law: tuple[str, ...], terms: tuple[str, ...]) -> bool:
        return (n_tets <= self.body.tet_capacity and n_edges <= self.edge_capacity and self.law.names == law
                and tuple(self.terms) == terms)

    def free(self) -> bool:
        return self.owner is None or self.owner() is None


_bundles: list[DeviceBundle] = []


def _round_up(n: int, floor: int = 8192) -> int:
    return max(floor, 1 << (max(int(n), 1) - 1).bit_length())


def build_terms(body: Body, names) -> tuple[object, dict]:
    """The inertia term and the named node and stencil terms on `body` (registry order)."""
    inertia = registry.entry("inertia").load()(body)
    return inertia, {name: registry.entry(name).load()(body, inertia) for name in names}


def lease(owner, n_tets: int, n_edges: int, law_terms, terms=()) -> DeviceBundle:
    """A free bundle that holds n_tets tets (and their up-to-4 n_tets split nodes) and n_edges
    edges with the tet law of `law_terms` and the node and stencil `terms` (registry names),
    allocating one if none fits. It stays leased while `owner` is alive."""
    law_terms = registry.canonical_tet_terms(law_terms)
    terms = tuple(e.name for e in registry.TERMS if e.name in set(terms))
    for bundle in _bundles:
        if bundle.free() and bundle.fits(n_tets, n_edges, law_terms, terms):
            bundle.owner = weakref.ref(owner)
            return bundle
    m = _round_up(n_tets)
    k = _round_up(n_edges)
    body = Body(m, 4 * m)
    law = TetLaw(body, law_terms)
    fracture = EdgeFracture(body, law, k)
    inertia, built = build_terms(body, terms)
    law.bind_time_step(inertia.dt)
    node = [t for name, t in built.items() if registry.entry(name).kind == registry.NODE]
    stencil = [t for name, t in built.items() if registry.entry(name).kind == registry.STENCIL]
    bundle = DeviceBundle(body, law, built, ImplicitEuler(body, law, inertia, node, stencil), fracture,
                          RigidChips(body), PlasticFlow(body, law, fracture.tet_failed), k, weakref.ref(owner))
    _bundles.append(bundle)
    return bundle
