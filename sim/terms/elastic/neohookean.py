"""The isotropic tet term: stable neo-Hookean elasticity with a PSD-projected Hessian.

Energy (Smith et al. 2018 in the form of Kim & Eberle 2022, "Dynamic Deformables" eq. 7.x):
    Psi(F) = mu/2 (I_C - 3) - mu (J - 1) + lam_s/2 (J - 1)^2,   lam_s = lam + mu
lam_s = lam + mu makes the linearisation at F = I equal to linear elasticity with Lame (mu, lam).
It has no log, so inverted tets (J < 0) have finite energy and a restoring force.

Hessian: for an isotropic energy in the rotation-variant SVD F = U diag(s) V^T (U, V rotations,
s_2 may be negative), dP = U dP^ V^T with dF^ = U^T dF V, where the diagonal of dF^ is acted on by
the 3x3 "scaling" block A = d2psi/ds2 and each off-diagonal pair (dF^_ij, dF^_ji) by a 2x2 block
with eigenvalues mu - s_k * g (mode (1,1)/sqrt2) and mu + s_k * g (mode (1,-1)/sqrt2), where
g = lam_s (J - 1) - mu and k is the third index. Projection clamps the 9 eigenvalues at zero.

Stored per tet for the products: U, W = Dm^-1 V and the principal blocks scaled by the tet's
weight f_t V_t (33 numbers), so H_t v costs three 3x3 products and the principal block."""
import taichi as ti

from fissure.sim import fem
from fissure.sim.model.body import fill_leading

vec3 = ti.math.vec3
mat3 = ti.math.mat3

# (i, j, k) for the three off-diagonal pairs; k is the index not in the pair
PAIRS = ((0, 1, 2), (0, 2, 1), (1, 2, 0))
PAIR_OF = {(0, 1): 0, (1, 0): 0, (0, 2): 1, (2, 0): 1, (1, 2): 2, (2, 1): 2}


@ti.func
def near_rest_invariants(F):
    """H = F - I, i2(H) (the sum of its principal 2x2 minors), det H and J - 1 = tr H + i2 + det H
    (the characteristic polynomial of H at -1): J - 1 and the energy without subtracting numbers
    near 1. At the small strains of a solid about to crack, mu/2 (I_C - 3) - mu (J - 1) in f32
    cancels to a few digits, and the line search then compares energies that differ by less than
    their round-off (Newton stalls a few tolerances from convergence)."""
    H = F - ti.Matrix.identity(float, 3)
    i2 = (H[0, 0] * H[1, 1] - H[0, 1] * H[1, 0] + H[0, 0] * H[2, 2] - H[0, 2] * H[2, 0]
          + H[1, 1] * H[2, 2] - H[1, 2] * H[2, 1])
    det_h = H.determinant()
    return H, i2, det_h, H.trace() + i2 + det_h


@ti.func
def snh_energy(F, mu, lam):
    """Stable neo-Hookean energy density (module docstring), as
    mu/2 |H|^2 - mu (i2 + det H) + lam_s/2 (J - 1)^2 (near_rest_invariants: the same function)."""
    H, i2, det_h, j_minus_1 = near_rest_invariants(F)
    return 0.5 * mu * (H * H).sum() - mu * (i2 + det_h) + 0.5 * (lam + mu) * j_minus_1**2


@ti.func
def snh_pk1(F, mu, lam):
    """P = dPsi/dF = mu F + (lam_s (J - 1) - mu) cof(F), with F - cof(F) as
    H + H^T - tr(H) I - cof(H) (cof(I + H) = I + tr(H) I - H^T + cof(H): no cancellation)."""
    H, _i2, _det_h, j_minus_1 = near_rest_invariants(F)
    shear = H + H.transpose() - H.trace() * ti.Matrix.identity(float, 3) - fem.cofactor(H)
    return mu * shear + (lam + mu) * j_minus_1 * fem.cofactor(F)


@ti.func
def snh_hessian_frame(F, mu, lam, project):
    """Principal-frame Hessian of the stable neo-Hookean energy: returns U, V, the 3x3 scaling
    block A and, per pair (PAIRS order), the 2x2 block [[a, b], [b, a]] as vectors pa, pb.
    `project` (runtime) clamps its eigenvalues at zero (projected Newton)."""
    U, S, V = fem.svd3(F)
    s = vec3(S[0, 0], S[1, 1], S[2, 2])
    J = s[0] * s[1] * s[2]
    lam_s = lam + mu
    g = lam_s * (J - 1.0) - mu
    dJ = vec3(s[1] * s[2], s[0] * s[2], s[0] * s[1])
    A = mu * ti.Matrix.identity(float, 3) + lam_s * dJ.outer_product(dJ)
    pa = vec3(0.0)
    pb = vec3(0.0)
    for p in ti.static(range(3)):
        i, j, k = PAIRS[p]
        A[i, j] += g * s[k]
        A[j, i] += g * s[k]
        l_flip = mu - g * s[k]  # eigenvalue of mode (1, 1)/sqrt2
        l_twist = mu + g * s[k]  # eigenvalue of mode (1, -1)/sqrt2
        if project:
            l_flip = ti.max(l_flip, 0.0)
            l_twist = ti.max(l_twist, 0.0)
        pa[p] = 0.5 * (l_flip + l_twist)
        pb[p] = 0.5 * (l_flip - l_twist)
    if project:
        A = fem.sym3_project_psd(A)
    return U, V, A, pa, pb


@ti.func
def apply_hessian_frame(U, V, A, pa, pb, dF):
    """dP = H : dF for the Hessian returned by snh_hessian_frame."""
    return U @ apply_hessian_principal(A, pa, pb, U.transpose() @ dF @ V) @ V.transpose()


@ti.func
def apply_hessian_principal(A, pa, pb, dFh):
    """dP^ = H^ : dF^ in the principal frame (dF^ = U^T dF V, dP = U dP^ V^T)."""
    d = A @ vec3(dFh[0, 0], dFh[1, 1], dFh[2, 2])
    dPh = mat3(0.0)
    for i in ti.static(range(3)):
        dPh[i, i] = d[i]
    for p in ti.static(range(3)):
        i, j, _k = PAIRS[p]
        x = dFh[i, j]
        y = dFh[j, i]
        dPh[i, j] = pa[p] * x + pb[p] * y
        dPh[j, i] = pb[p] * x + pa[p] * y
    return dPh


def _vertex_block(U: mat3, V: mat3, A: mat3, pa: vec3, pb: vec3, ba: vec3) -> mat3:
    """Diagonal 3x3 block of the projected Hessian for the vertex with shape gradient ba:
    K = U Kh U^T, Kh = diag(bh) A diag(bh) + diag(sum_j pa_ij bh_j^2) + [pb_il bh_i bh_l]."""
    bh = V.transpose() @ ba
    Kh = mat3(0.0)
    for i in ti.static(range(3)):
        for l in ti.static(range(3)):
            Kh[i, l] += A[i, l] * bh[i] * bh[l]
            if ti.static(i != l):
                Kh[i, l] += pb[PAIR_OF[(i, l)]] * bh[i] * bh[l]
                Kh[i, i] += pa[PAIR_OF[(i, l)]] * bh[l] * bh[l]
    return U @ Kh @ U.transpose()


_vertex_block_separate = ti.real_func(_vertex_block)
_vertex_block_inline = ti.func(_vertex_block)


@ti.func
def vertex_block(U, V, A, pa, pb, ba):
    """_vertex_block, compiled once per kernel where the backend allows (fem.svd3): its four
    inlined copies were two thirds of the assembly kernel's compile time."""
    K = mat3(0.0)
    if ti.static(fem.separate_functions()):
        K = _vertex_block_separate(U, V, A, pa, pb, ba)
    else:
        K = _vertex_block_inline(U, V, A, pa, pb, ba)
    return K


@ti.data_oriented
class StableNeoHookean:
    """Tet term (sim.terms.elastic.law): per-tet Lame parameters mu, lam."""

    name = "stable_neohookean"
    parameters = ("mu", "lam")

    def __init__(self, body):
        m = body.tet_capacity
        self.body = body
        self.mu = ti.field(float, m)
        self.lam = ti.field(float, m)
        self.hU = ti.Matrix.field(3, 3, float, m)
        self.hW = ti.Matrix.field(3, 3, float, m)
        self.hA = ti.Matrix.field(3, 3, float, m)
        self.hpa = ti.Vector.field(3, float, m)
        self.hpb = ti.Vector.field(3, float, m)

    def load(self, per_tet: dict) -> None:
        fill_leading(self.mu, per_tet["mu"])
        fill_leading(self.lam, per_tet["lam"])

    @ti.func
    def weight(self, t):
        return self.body.degradation[t] * self.body.rest_volume[t]

    @ti.func
    def energy(self, t, F):
        return snh_energy(F, self.mu[t], self.lam[t])

    @ti.func
    def pk1(self, t, F):
        return snh_pk1(F, self.mu[t], self.lam[t])

    @ti.func
    def assemble(self, t, F, w, project):
        mu, lam = self.mu[t], self.lam[t]
        P = snh_pk1(F, mu, lam)
        U, V, A, pa, pb = snh_hessian_frame(F, mu, lam, project)
        Binv = self.body.Binv[t]
        self.hU[t], self.hW[t] = U, Binv @ V
        self.hA[t], self.hpa[t], self.hpb[t] = w * A, w * pa, w * pb
        b = fem.shape_gradients(Binv)
        return (P, vertex_block(U, V, A, pa, pb, b[0]), vertex_block(U, V, A, pa, pb, b[1]),
                vertex_block(U, V, A, pa, pb, b[2]), vertex_block(U, V, A, pa, pb, b[3]))

    @ti.func
    def product(self, t, dDs):
        """(H_t v) for vertices 1..3 as columns: U dP^ W^T with dF^ = U^T dDs W."""
        dFh = self.hU[t].transpose() @ (dDs @ self.hW[t])
        G = self.hU[t] @ apply_hessian_principal(self.hA[t], self.hpa[t], self.hpb[t], dFh)
        return G @ self.hW[t].transpose()
