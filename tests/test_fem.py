"""Element level: the stable neo-Hookean energy, its stress and its projected Hessian, checked by
finite differences, against linear elasticity, and for positive semi-definiteness."""
import numpy as np
import taichi as ti

from fissure.sim import fem
from fissure.sim.model.material import lame
from fissure.sim.terms.elastic import neohookean as snh

MU, LAM = lame(1e6, 0.45)
mat3 = ti.math.mat3


@ti.kernel
def _energy_and_stress(F: ti.types.ndarray(dtype=mat3, ndim=1), psi: ti.types.ndarray(ndim=1),
                       P: ti.types.ndarray(dtype=mat3, ndim=1), mu: float, lam: float):
    for i in F:
        psi[i] = snh.snh_energy(F[i], mu, lam)
        P[i] = snh.snh_pk1(F[i], mu, lam)


@ti.kernel
def _hessian_apply(F: ti.types.ndarray(dtype=mat3, ndim=1), dF: ti.types.ndarray(dtype=mat3, ndim=1),
                   dP: ti.types.ndarray(dtype=mat3, ndim=1), mu: float, lam: float, project: ti.i32):
    for i in F:
        U, V, A, pa, pb = snh.snh_hessian_frame(F[i], mu, lam, project != 0)
        dP[i] = snh.apply_hessian_frame(U, V, A, pa, pb, dF[i])


@ti.kernel
def _project(A: ti.types.ndarray(dtype=mat3, ndim=1), out: ti.types.ndarray(dtype=mat3, ndim=1)):
    for i in A:
        out[i] = fem.sym3_project_psd(A[i])


def energy_and_stress(F):
    F = np.ascontiguousarray(F, dtype=np.float64)
    psi, P = np.zeros(len(F)), np.zeros_like(F)
    _energy_and_stress(F, psi, P, MU, LAM)
    return psi, P


def hessian_apply(F, dF, project=False):
    F = np.ascontiguousarray(F, dtype=np.float64)
    dF = np.ascontiguousarray(np.broadcast_to(dF, F.shape), dtype=np.float64)
    out = np.zeros_like(F)
    _hessian_apply(F, dF, out, MU, LAM, int(project))
    return out


def random_F(n, seed, scale=0.4, inverted=0):
    rng = np.random.default_rng(seed)
    F = np.eye(3) + scale * rng.normal(size=(n, 3, 3))
    F[:inverted, :, 0] *= -1
    return F


def test_energy_and_stress_are_the_textbook_stable_neohookean_forms_at_any_strain():
    """The near-rest forms (no subtraction of numbers near 1) are the same functions as
    mu/2 (I_C - 3) - mu (J - 1) + lam_s/2 (J - 1)^2 and mu F + (lam_s (J - 1) - mu) cof F, from
    strains of 1e-7 to large, inverted deformations."""
    F = np.concatenate([random_F(40, 7, inverted=10), random_F(20, 8, scale=1e-4), random_F(20, 9, scale=1e-7)])
    J = np.linalg.det(F)
    lam_s = LAM + MU
    psi_textbook = 0.5 * MU * (np.einsum("nij,nij->n", F, F) - 3.0) - MU * (J - 1.0) + 0.5 * lam_s * (J - 1.0) ** 2
    cof = J[:, None, None] * np.linalg.inv(F).transpose(0, 2, 1)
    P_textbook = MU * F + (lam_s * (J - 1.0) - MU)[:, None, None] * cof
    psi, P = energy_and_stress(F)
    assert np.allclose(P, P_textbook, rtol=1e-9, atol=1e-9 * MU)
    big = slice(0, 40)
    assert np.allclose(psi[big], psi_textbook[big], rtol=1e-9, atol=1e-9 * MU)
    # near rest the textbook form has lost digits to cancellation (~1e-16 MU absolute in f64), the
    # near-rest one keeps its relative precision: compare with the quadratic (linear-elastic) limit
    H = F[40:] - np.eye(3)
    eps = 0.5 * (H + H.transpose(0, 2, 1))
    tr = np.trace(eps, axis1=1, axis2=2)
    linear = MU * np.einsum("nij,nij->n", eps, eps) + 0.5 * LAM * tr**2
    scale = np.abs(H).max(axis=(1, 2))
    assert np.all(np.abs(psi[40:] - linear) <= 20 * scale * linear + 1e-12 * linear)


def test_stress_is_the_energy_gradient():
    F = random_F(40, 0, inverted=10)
    dF = np.random.default_rng(1).normal(size=F.shape)
    h = 1e-6
    psi_p, _ = energy_and_stress(F + h * dF)
    psi_m, _ = energy_and_stress(F - h * dF)
    _, P = energy_and_stress(F)
    fd = (psi_p - psi_m) / (2 * h)
    assert np.allclose(np.einsum("nij,nij->n", P, dF), fd, rtol=1e-6, atol=1e-6 * MU)


def test_hessian_is_the_stress_derivative():
    F = random_F(40, 2, inverted=10)
    dF = np.random.default_rng(3).normal(size=F.shape)
    h = 1e-6
    fd = (energy_and_stress(F + h * dF)[1] - energy_and_stress(F - h * dF)[1]) / (2 * h)
    assert np.allclose(hessian_apply(F, dF), fd, rtol=1e-5, atol=1e-5 * (MU + LAM))


def test_rest_linearisation_is_linear_elasticity_with_the_given_lame_parameters():
    dF = np.random.default_rng(4).normal(size=(5, 3, 3))
    expected = MU * (dF + dF.transpose(0, 2, 1)) + LAM * np.trace(dF, axis1=1, axis2=2)[:, None, None] * np.eye(3)
    got = hessian_apply(np.tile(np.eye(3), (5, 1, 1)), dF, project=True)
    assert np.allclose(got, expected, rtol=1e-10, atol=1e-6)
    psi, P = energy_and_stress(np.eye(3)[None])
    assert abs(psi[0]) < 1e-6 and np.abs(P).max() < 1e-6


def _hessian_matrix(F, project):
    basis = np.eye(9).reshape(9, 3, 3)
    cols = [hessian_apply(F, basis[k], project) for k in range(9)]
    return np.stack([c.reshape(len(F), 9) for c in cols], axis=2)  # [n, 9, 9]


def test_projected_hessian_is_psd_and_exact_where_the_hessian_already_is():
    F = random_F(60, 5, scale=0.9, inverted=20)
    H = _hessian_matrix(F, project=False)
    Hp = _hessian_matrix(F, project=True)
    assert np.allclose(H, H.transpose(0, 2, 1), atol=1e-6 * MU)
    eig_raw = np.linalg.eigvalsh(H)
    eig = np.linalg.eigvalsh(Hp)
    assert (eig_raw.min(axis=1) < 0).sum() >= 10  # the test covers indefinite cases
    assert eig.min() > -1e-9 * np.abs(eig).max()
    # projection = eigenvalue clamp of the exact Hessian
    w, Q = np.linalg.eigh(H)
    clamped = np.einsum("nij,nj,nkj->nik", Q, np.maximum(w, 0), Q)
    assert np.allclose(Hp, clamped, atol=1e-7 * np.abs(H).max())


def test_sym3_projection_matches_eigen_clamp_including_repeated_eigenvalues():
    rng = np.random.default_rng(6)
    Q = np.linalg.qr(rng.normal(size=(50, 3, 3)))[0]
    w = rng.normal(size=(50, 3))
    w[:10, 1] = w[:10, 0]  # repeated
    w[10:15] = [-1.0, -1.0, 2.0]
    w[15:20] = [-2.0, 3.0, 3.0]
    A = np.einsum("nij,nj,nkj->nik", Q, w, Q)
    out = np.zeros_like(A)
    _project(A, out)
    expected = np.einsum("nij,nj,nkj->nik", Q, np.maximum(w, 0), Q)
    assert np.allclose(out, expected, atol=1e-9)


@ti.kernel
def _inverses(A: ti.types.ndarray(dtype=mat3, ndim=1), spd: ti.types.ndarray(dtype=mat3, ndim=1),
              cofactor: ti.types.ndarray(dtype=mat3, ndim=1)):
    for i in A:
        spd[i] = fem.spd_inverse3(A[i])
        cofactor[i] = A[i].inverse()


def test_the_spd_inverse_holds_where_the_cofactor_inverse_loses_the_determinant():
    """A node's diagonal block: its inertia plus a stiff contact along one normal, m I + k n n^T.
    At k/m = 1e12 (in f64; 6e4 was enough in f32) the cofactor inverse divides by a determinant
    lost to cancellation; the Cholesky one is still the inverse. On well-conditioned SPD blocks
    both agree."""
    rng = np.random.default_rng(7)
    n = rng.normal(size=(20, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    stiff = np.eye(3) + 1e12 * np.einsum("ni,nj->nij", n, n)
    Q = np.linalg.qr(rng.normal(size=(20, 3, 3)))[0]
    plain = np.einsum("nij,nj,nkj->nik", Q, rng.uniform(0.5, 5.0, size=(20, 3)), Q)
    A = np.concatenate([stiff, plain])
    spd, cofactor = np.zeros_like(A), np.zeros_like(A)
    _inverses(A, spd, cofactor)
    residual = np.abs(np.einsum("nij,njk->nik", spd, A) - np.eye(3)).max(axis=(1, 2))
    assert residual.max() < 1e-3
    bad = ~np.isfinite(cofactor[:20]).all(axis=(1, 2)) | (np.abs(np.einsum("nij,njk->nik", cofactor[:20], stiff)
                                                               - np.eye(3)).max(axis=(1, 2)) > 0.1)
    assert bad.sum() >= 10  # the cofactor inverse fails on most of the stiff blocks
    assert np.allclose(spd[20:], np.linalg.inv(plain), rtol=1e-12, atol=1e-12)


def _svd_and_blocks_kernel():
    """A fresh kernel (compiled at its first call, so for whichever path separate_functions names
    then): the SVD and the four vertex blocks of each F."""
    @ti.kernel
    def kernel(F: ti.types.ndarray(dtype=mat3, ndim=1), out: ti.types.ndarray(dtype=mat3, ndim=2)):
        for i in F:
            U, S, V = fem.svd3(F[i])
            out[i, 0], out[i, 1], out[i, 2] = U, S, V
            W, V2, A, pa, pb = snh.snh_hessian_frame(F[i], MU, LAM, True)
            b = fem.shape_gradients(F[i].inverse())
            for a in ti.static(range(4)):
                out[i, 3 + a] = snh.vertex_block(W, V2, A, pa, pb, b[a])

    return kernel


def test_functions_compiled_once_give_the_inlined_functions_bits(monkeypatch):
    """The CPU compiles the SVD and the vertex block as functions of their own (sim.fem.svd3);
    a GPU inlines them. Both paths compile, and give the same bytes."""
    F = (np.eye(3) + 0.3 * np.random.default_rng(3).normal(size=(64, 3, 3))).astype(np.float64)
    F[:8, :, 0] *= -1.0  # inverted tets too
    separate = np.zeros((64, 7, 3, 3))
    _svd_and_blocks_kernel()(F, separate)
    assert fem.separate_functions()  # the session runs on the CPU
    monkeypatch.setattr(fem, "separate_functions", lambda: False)
    inlined = np.zeros_like(separate)
    _svd_and_blocks_kernel()(F, inlined)
    assert np.isfinite(separate).all() and np.abs(separate).max() > 0
    assert separate.tobytes() == inlined.tobytes()
