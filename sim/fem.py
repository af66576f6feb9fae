"""Element math for linear tets shared by every energy term: deformation gradient, cofactor,
Cauchy stress from PK1, symmetric 3x3 eigenvalues and PSD projection, shape gradients. The
constitutive laws themselves are energy terms (sim.terms)."""
import taichi as ti

vec3 = ti.math.vec3
mat3 = ti.math.mat3


def separate_functions() -> bool:
    """Whether the kernels compile for the CPU, whose LLVM backend links separately compiled Taichi
    functions (ti.real_func). Elsewhere every function is inlined: SPIR-V (Vulkan) has no such
    functions, and CUDA's have not been tried with these kernels."""
    from taichi.lang import impl

    return impl.current_cfg().arch in (ti.x64, ti.arm64)


@ti.real_func
def _svd3_separate(F: mat3) -> (mat3, mat3, mat3):
    U, S, V = ti.svd(F)
    return U, S, V


@ti.func
def svd3(F):
    """ti.svd (rotation-variant: U, V rotations, S diagonal, S[2, 2] may be negative) compiled once
    as a function of its own where the backend allows: its unrolled Jacobi sweeps are the largest
    piece of code in the elastic kernels, and every inlined copy costs seconds of compile."""
    U, S, V = mat3(0.0), mat3(0.0), mat3(0.0)
    if ti.static(separate_functions()):
        U, S, V = _svd3_separate(F)
    else:
        U, S, V = ti.svd(F)
    return U, S, V


@ti.func
def edge_matrix(x0, x1, x2, x3):
    """Ds = [x1-x0, x2-x0, x3-x0] (also of vertex displacements: dDs)."""
    return mat3([[x1[0] - x0[0], x2[0] - x0[0], x3[0] - x0[0]],
                 [x1[1] - x0[1], x2[1] - x0[1], x3[1] - x0[1]],
                 [x1[2] - x0[2], x2[2] - x0[2], x3[2] - x0[2]]])


@ti.func
def deformation_gradient(x0, x1, x2, x3, Binv):
    """F = Ds Dm^-1 (Binv = Dm^-1 of the rest tet, or of its plastic rest shape)."""
    return edge_matrix(x0, x1, x2, x3) @ Binv


@ti.func
def vertex_forces(f):
    """The four vertex vectors of a tet from the columns (vertices 1..3) of f; vertex 0 gets
    minus their sum (translation invariance)."""
    f1, f2, f3 = vec3(f[0, 0], f[1, 0], f[2, 0]), vec3(f[0, 1], f[1, 1], f[2, 1]), vec3(f[0, 2], f[1, 2], f[2, 2])
    return -(f1 + f2 + f3), f1, f2, f3


@ti.func
def cofactor(F):
    """dJ/dF: columns f1 x f2, f2 x f0, f0 x f1."""
    c0 = F[:, 1].cross(F[:, 2])
    c1 = F[:, 2].cross(F[:, 0])
    c2 = F[:, 0].cross(F[:, 1])
    return mat3([[c0[0], c1[0], c2[0]], [c0[1], c1[1], c2[1]], [c0[2], c1[2], c2[2]]])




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
def spd_inverse3(A):
    """Inverse of a symmetric positive definite 3x3 by its Cholesky factor, A^-1 = L^-T L^-1:
    the cofactor inverse divides by a determinant that, for a light node pressed by a stiff
    contact (7.7 I plus 4.6e5 n n^T: a condition of 6e4), f32 loses entirely to cancellation
    (0, so the inverse is inf), while the factor keeps about cond x eps. Not positive definite:
    the cofactor inverse."""
    out = ti.Matrix.zero(float, 3, 3)
    factored = False
    l00 = ti.sqrt(ti.max(A[0, 0], 0.0))
    if l00 > 0:
        l10, l20 = A[1, 0] / l00, A[2, 0] / l00
        d11 = A[1, 1] - l10 * l10
        if d11 > 0:
            l11 = ti.sqrt(d11)
            l21 = (A[2, 1] - l20 * l10) / l11
            d22 = A[2, 2] - l20 * l20 - l21 * l21
            if d22 > 0:
                l22 = ti.sqrt(d22)
                m00, m11, m22 = 1.0 / l00, 1.0 / l11, 1.0 / l22
                m10 = -l10 * m00 * m11
                m21 = -l21 * m11 * m22
                m20 = -(l20 * m00 + l21 * m10) * m22
                M = ti.Matrix([[m00, 0.0, 0.0], [m10, m11, 0.0], [m20, m21, m22]])
                out = M.transpose() @ M
                factored = True
    if not factored:
        out = A.inverse()
    return out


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
def shape_gradients(Binv):
    """b_a with dF = dx_a (x) b_a: rows of Dm^-1 for vertices 1..3, minus their sum for vertex 0."""
    b1 = vec3(Binv[0, 0], Binv[0, 1], Binv[0, 2])
    b2 = vec3(Binv[1, 0], Binv[1, 1], Binv[1, 2])
    b3 = vec3(Binv[2, 0], Binv[2, 1], Binv[2, 2])
    return -(b1 + b2 + b3), b1, b2, b3
