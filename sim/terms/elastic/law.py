"""A tet law: the tet energy terms of a body, summed, chosen when the body's buffers are built and
compiled into the solver's kernels (a static loop over the terms: no per-tet branching on a model
name at run time).

A tet term is a `@ti.data_oriented` class with
    name, parameters              its registry name and the per-tet arrays `load` reads
    load(per_tet)                 per-tet parameters from numpy (host)
    weight(t) -> w                the tet's weight for this term, f V: its degradation (the
                                  matrix's or the fibres', sim.model.body) times the rest volume
    energy(t, F) -> Psi           energy density at the elastic deformation gradient F (ti.func)
    pk1(t, F) -> P                dPsi/dF, undamaged (ti.func)
    assemble(t, F, w, project) -> (P, K_0, K_1, K_2, K_3)
                                  P and the 3x3 diagonal Hessian block of each vertex, per unit
                                  weight; stores what its products need, scaled by w
                                  (`project`: PSD-projected Hessian)
    product(t, dDs) -> f          (H_t v) for vertices 1..3 as the columns of f, weighted, from
                                  the vertex vectors' edge matrix dDs = [v1 - v0, v2 - v0, v3 - v0]
                                  (vertex 0 gets -(f1 + f2 + f3))
Every damage, plastic or rest-shape effect reaches a term through F (built from the body's
elastic rest shape Dm^-1, sim.model.body) and its weight; a term never sees the solver."""
import taichi as ti

from fissure.sim import fem
from fissure.sim.terms import registry


@ti.func
def _where_weighted(w, F):
    """F where the term has weight, else the rest state: a term a tet has lost (degradation 0)
    adds exactly nothing, however far its limp tet is stretched (at F ~ 1e3 its f32 Hessian
    overflows, and 0 x inf is NaN)."""
    out = F
    if w <= 0:
        out = ti.Matrix.identity(float, 3)
    return out


@ti.data_oriented
class TetLaw:
    def __init__(self, body, names):
        self.body = body
        self.names = registry.canonical_tet_terms(names)
        if not self.names:
            raise ValueError("a tet law needs at least one term")
        self.terms = [registry.entry(name).load()(body) for name in self.names]

    def load(self, per_tet: dict) -> None:
        for term in self.terms:
            term.load(per_tet)

    def bind_time_step(self, dt) -> None:
        """Terms of the step's rate (a dissipative term: its `dt`) read the inertia's dt field,
        sub-steps' included; before any kernel that uses them compiles."""
        for term in self.terms:
            if hasattr(term, "dt"):
                term.dt = dt

    @ti.func
    def energy(self, t, F):
        """sum_k w_k Psi_k(F): the tet's share of the incremental potential."""
        w = self.terms[0].weight(t)
        e = w * self.terms[0].energy(t, _where_weighted(w, F))
        for k in ti.static(range(1, len(self.terms))):
            wk = self.terms[k].weight(t)
            e += wk * self.terms[k].energy(t, _where_weighted(wk, F))
        return e

    @ti.func
    def pk1(self, t, F):
        """The undamaged first Piola-Kirchhoff stress of the stored-energy terms (what loads the
        tet's edges and what yields; a dissipative term's viscous stress is not in it)."""
        P = ti.Matrix.zero(float, 3, 3)
        for k in ti.static(range(len(self.terms))):
            if ti.static(not getattr(self.terms[k], "dissipative", False)):
                P += self.terms[k].pk1(t, F)
        return P

    @ti.func
    def stored_energy(self, t, F):
        """sum_k w_k Psi_k(F) over the terms that store energy (energy() less a dissipative
        term's share of the step's potential): what the measures call elastic."""
        e = 0.0
        for k in ti.static(range(len(self.terms))):
            if ti.static(not getattr(self.terms[k], "dissipative", False)):
                wk = self.terms[k].weight(t)
                e += wk * self.terms[k].energy(t, _where_weighted(wk, F))
        return e

    @ti.func
    def weighted_pk1(self, t, F):
        """sum_k w_k P_k: the stress the tet pushes its nodes with, times its rest volume (its
        degradation and any viscous stress in it)."""
        P = ti.Matrix.zero(float, 3, 3)
        for k in ti.static(range(len(self.terms))):
            wk = self.terms[k].weight(t)
            P += wk * self.terms[k].pk1(t, _where_weighted(wk, F))
        return P

    @ti.func
    def gradient(self, t, F):
        """Weighted gradient w_k P_k b_a of each vertex a, summed over the terms; nothing stored
        (what assemble returns first, for forces read between solves)."""
        b = fem.shape_gradients(self.body.Binv[t])
        P = self.weighted_pk1(t, F)
        return P @ b[0], P @ b[1], P @ b[2], P @ b[3]

    @ti.func
    def assemble(self, t, F, project):
        """Weighted gradient w_k P_k b_a and diagonal blocks w_k K_k,a of each vertex a (shape
        gradients b_a), summed over the terms, with the terms' product data stored."""
        b = fem.shape_gradients(self.body.Binv[t])
        w = self.terms[0].weight(t)
        P, K0, K1, K2, K3 = self.terms[0].assemble(t, _where_weighted(w, F), w, project)
        g0, g1, g2, g3 = w * (P @ b[0]), w * (P @ b[1]), w * (P @ b[2]), w * (P @ b[3])
        K0, K1, K2, K3 = w * K0, w * K1, w * K2, w * K3
        for k in ti.static(range(1, len(self.terms))):
            wk = self.terms[k].weight(t)
            Pk, L0, L1, L2, L3 = self.terms[k].assemble(t, _where_weighted(wk, F), wk, project)
            g0 += wk * (Pk @ b[0])
            g1 += wk * (Pk @ b[1])
            g2 += wk * (Pk @ b[2])
            g3 += wk * (Pk @ b[3])
            K0 += wk * L0
            K1 += wk * L1
            K2 += wk * L2
            K3 += wk * L3
        return g0, g1, g2, g3, K0, K1, K2, K3

    @ti.func
    def product(self, t, dDs):
        f = self.terms[0].product(t, dDs)
        for k in ti.static(range(1, len(self.terms))):
            f += self.terms[k].product(t, dDs)
        return f
