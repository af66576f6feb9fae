"""Element math for linear tets: deformation gradient, the stable neo-Hookean energy, its PK1 and
Cauchy stress, and its PSD-projected Hessian in the principal frame.

Energy (Smith et al. 2018 in the form of Kim & Eberle 2022, "Dynamic Deformables" eq. 7.x):
    Psi(F) = mu/2 (I_C - 3) - mu (J - 1) + lam_s/2 (J - 1)^2,   lam_s = lam + mu
lam_s = lam + mu makes the linearisation at F = I equal to linear elasticity with Lame (mu, lam).
It has no log, so inverted tets (J < 0) have finite energy and a restoring force.

Hessian: for an isotropic energy in the rotation-variant SVD F = U diag(s) V^T (U, V rotations,
s_2 may be negative), dP = U dP^ V^T with dF^ = U^T dF V, where the diagonal of dF^ is acted on by
the 3x3 "scaling" block A = d2psi/ds2 and each off-diagonal pair (dF^_ij, dF^_ji) by a 2x2 block
with eigenvalues mu - s_k * g (mode (1,1)/sqrt2) and mu + s_k * g (mode (1,-1)/sqrt2), where
g = lam_s (J - 1) - mu and k is the third index. Projection clamps the 9 eigenvalues at zero."""
import taichi as ti

vec3 = ti.math.vec3
mat3 = ti.math.mat3

# (i, j, k) for the three off-diagonal pairs; k is the index not in the pair
PAIRS = ((0, 1, 2), (0, 2, 1), (1, 2, 0))


@ti.func
def deformation_gradient(x0, x1, x2, x3, Binv):
    """F = Ds Dm^-1 with Ds = [x1-x0, x2-x0, x3-x0] (Binv = Dm^-1 of the rest tet)."""
    Ds = mat3([[x1[0] - x0[0], x2[0] - x0[0], x3[0] - x0[0]],
               [x1[1] - x0[1], x2[1] - x0[1], x3[1] - x0[1]],
               [x1[2] - x0[2], x2[2] - x0[2], x3[2] - x0[2]]])
    return Ds @ Binv


@ti.func
def cofactor(F):
    """dJ/dF: columns f1 x f2, f2 x f0, f0 x f1."""
    c0 = F[:, 1].cross(F[:, 2])
    c1 = F[:, 2].cross(F[:, 0])
    c2 = F[:, 0].cross(F[:, 1])
    return mat3([[c0[0], c1[0], c2[0]], [c0[1], c1[1], c2[1]], [c0[2], c1[2], c2[2]]])


@ti.func
def snh_energy(F, mu, lam):
    """Stable neo-Hookean energy density (module docstring)."""
    J = F.determinant()
    lam_s = lam + mu
    return 0.5 * mu * ((F * F).sum() - 3.0) - mu * (J - 1.0) + 0.5 * lam_s * (J - 1.0) ** 2


@ti.func
def snh_pk1(F, mu, lam):
    """P = dPsi/dF = mu F + (lam_s (J - 1) - mu) cof(F)."""
    J = F.determinant()
    return mu * F + ((lam + mu) * (J - 1.0) - mu) * cofactor(F)


@ti.func
def cauchy_stress(F, P):
    """sigma = P F^T / J (J clamped away from zero so crushed tets do not produce inf)."""
    J = F.determinant()
    Js = ti.max(ti.abs(J), 1e-6) * (1.0 if J >= 0 else -1.0)
    return (P @ F.transpose()) / Js


@ti.func
def sym3_eigenvalues(A):
    """Ascending eigenvalues of a symmetric 3x3 (trigonometric method, Smith 1961)."""
    q = (A[0, 0] + A[1, 1] + A[2, 2]) / 3.0
    p1 = A[0, 1] ** 2 + A[0, 2] ** 2 + A[1, 2] ** 2
    p2 = (A[0, 0] - q) ** 2 + (A[1, 1] - q) ** 2 + (A[2, 2] - q) ** 2 + 2.0 * p1
    p = ti.sqrt(p2 / 6.0)
    lo, mid, hi = q, q, q
    if p > 0:
        B = (A - q * ti.Matrix.identity(float, 3)) / p
        r = ti.min(ti.max(0.5 * B.determinant(), -1.0), 1.0)
        phi = ti.acos(r) / 3.0
        hi = q + 2.0 * p * ti.cos(phi)
        lo = q + 2.0 * p * ti.cos(phi + 2.0 * ti.math.pi / 3.0)
        mid = 3.0 * q - lo - hi
    return lo, mid, hi


@ti.func
def sym3_eigenvector(A, lam):
    """Unit eigenvector of a simple eigenvalue: the longest cross product of rows of A - lam I."""
    M = A - lam * ti.Matrix.identity(float, 3)
    r0 = vec3(M[0, 0], M[0, 1], M[0, 2])
    r1 = vec3(M[1, 0], M[1, 1], M[1, 2])
    r2 = vec3(M[2, 0], M[2, 1], M[2, 2])
    best = r0.cross(r1)
    c = r0.cross(r2)
    if c.norm_sqr() > best.norm_sqr():
        best = c
    c = r1.cross(r2)
    if c.norm_sqr() > best.norm_sqr():
        best = c
    return best / ti.max(best.norm(), 1e-300)


@ti.func
def is_positive_definite3(A):
    """Sylvester's criterion on a symmetric 3x3."""
    m2 = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    return A[0, 0] > 0 and m2 > 0 and A.determinant() > 0


@ti.func
def sym3_project_psd(A):
    """Clamp the eigenvalues of a symmetric 3x3 at zero. Only simple eigenvalues need vectors:
    with one negative eigenvalue subtract its part, with two keep only the positive one's part.
    (ti.sym_eig returns NaN for the repeated eigenvalues of the rest state.)"""
    out = A
    if not is_positive_definite3(A):
        lo, mid, hi = sym3_eigenvalues(A)
        if hi <= 0:
            out = mat3(0.0)
        elif mid >= 0:
            if lo < 0:
                v = sym3_eigenvector(A, lo)
                out = A - lo * v.outer_product(v)
        else:
            v = sym3_eigenvector(A, hi)
            out = hi * v.outer_product(v)
    return out


@ti.func
def snh_hessian_frame(F, mu, lam, project):
    """Principal-frame Hessian of the stable neo-Hookean energy: returns U, V, the 3x3 scaling
    block A and, per pair (PAIRS order), the 2x2 block [[a, b], [b, a]] as vectors pa, pb.
    `project` (runtime) clamps its eigenvalues at zero (projected Newton)."""
    U, S, V = ti.svd(F)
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
        A = sym3_project_psd(A)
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


@ti.func
def shape_gradients(Binv):
    """b_a with dF = dx_a (x) b_a: rows of Dm^-1 for vertices 1..3, minus their sum for vertex 0."""
    b1 = vec3(Binv[0, 0], Binv[0, 1], Binv[0, 2])
    b2 = vec3(Binv[1, 0], Binv[1, 1], Binv[1, 2])
    b3 = vec3(Binv[2, 0], Binv[2, 1], Binv[2, 2])
    return -(b1 + b2 + b3), b1, b2, b3
