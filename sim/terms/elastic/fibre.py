"""The fibre tet term: anisotropic elasticity along a per-tet fibre direction a (rest space).

Mandal et al. 2022 suppl. eq. 7 (Kim, de Goes & Iben 2019, "Anisotropic elasticity for
inversion-safety and element rehabilitation"):

    Psi_AA = k/2 (sqrt(I5) - sign(I4))^2,   I5 = |F a|^2,   I4 = a^T S a,   k = fibre_stiffness * mu

with F = R S the polar decomposition from the rotation-variant SVD, so that I4 < 0 when the
fibre is inverted; then the energy pushes the fibre back out instead of letting it settle
inverted. For det F > 0, S is positive definite and I4 > 0, so the SVD is needed only for
inverted tets.

    P = k (1 - s / sqrt(I5)) F a a^T,   s = sign(I4)

Hessian (Kim et al. 2019 Sec. 4, formulas only): with n = F a / |F a|, dP = K (dF a) a^T where
K = c (I - n n^T) + k n n^T and c = k (1 - s / sqrt(I5)); its eigenvalues are k (the fibre
stretching mode) and c twice (the fibre turning modes, negative while a fibre is compressed).
Projection clamps c at zero. For the products only K (times the tet's weight) and Dm^-1 a are
stored: H_t v for vertex b is q (Dm^-1 a)_b with q = K dDs (Dm^-1 a)."""
import taichi as ti

from fissure.sim import fem
from fissure.sim.model.body import fill_leading

vec3 = ti.math.vec3
mat3 = ti.math.mat3
TINY_STRETCH = 1e-6  # |F a| below this: a crushed fibre has no direction


@ti.func
def fibre_sign(F, a):
    """sign(I4), I4 = a^T S a with S = V Sigma V^T of the rotation-variant SVD (+1 at I4 = 0)."""
    s = 1.0
    if F.determinant() <= 0:
        _U, Sig, V = fem.svd3(F)
        if a.dot(V @ Sig @ V.transpose() @ a) < 0:
            s = -1.0
    return s


@ti.func
def fibre_energy(F, a, k):
    """Mandal et al. 2022 suppl. eq. 7."""
    Fa = F @ a
    return 0.5 * k * (Fa.norm() - fibre_sign(F, a)) ** 2


@ti.func
def fibre_pk1(F, a, k):
    """P = k (F a - s n) a^T with n = F a / |F a| (0 for a crushed fibre)."""
    Fa = F @ a
    stretch = Fa.norm()
    n = vec3(0.0)
    if stretch > TINY_STRETCH:
        n = Fa / stretch
    return k * (Fa - fibre_sign(F, a) * n).outer_product(a)


@ti.func
def fibre_stiffness_matrix(F, a, k, project):
    """K of dP = K (dF a) a^T (module docstring); `project` clamps c at zero."""
    Fa = F @ a
    stretch = Fa.norm()
    n = vec3(0.0)
    if stretch > TINY_STRETCH:
        n = Fa / stretch
    c = k * (1.0 - fibre_sign(F, a) / ti.max(stretch, TINY_STRETCH))
    if project:
        c = ti.max(c, 0.0)
    return c * ti.Matrix.identity(float, 3) + (k - c) * n.outer_product(n)


@ti.data_oriented
class Fibre:
    """Tet term (sim.terms.elastic.law): per-tet stiffness k = fibre_stiffness * mu and unit direction
    a (zero where a material has no fibres)."""

    name = "fibre"
    parameters = ("fibre_k", "fibre")

    def __init__(self, body):
        m = body.tet_capacity
        self.body = body
        self.k = ti.field(float, m)
        self.a = ti.Vector.field(3, float, m)
        self.ha = ti.Vector.field(3, float, m)  # Dm^-1 a at the last assembly
        self.hK = ti.Matrix.field(3, 3, float, m)  # weighted K

    def load(self, per_tet: dict) -> None:
        fill_leading(self.k, per_tet["fibre_k"])
        fill_leading(self.a, per_tet["fibre"])

    @ti.func
    def weight(self, t):
        """The fibres degrade on their own (sim.fracture.edges): a tet whose bonds across the fibres
        broke keeps its fibres, so it still resists stretching along them but not opening
        or sliding across them."""
        return self.body.fibre_degradation[t] * self.body.rest_volume[t]

    @ti.func
    def energy(self, t, F):
        return fibre_energy(F, self.a[t], self.k[t])

    @ti.func
    def pk1(self, t, F):
        return fibre_pk1(F, self.a[t], self.k[t])

    @ti.func
    def assemble(self, t, F, w, project):
        a, k = self.a[t], self.k[t]
        K = fibre_stiffness_matrix(F, a, k, project)
        ha = self.body.Binv[t] @ a
        self.ha[t] = ha
        self.hK[t] = w * K
        h0 = -(ha[0] + ha[1] + ha[2])
        return fibre_pk1(F, a, k), h0 * h0 * K, ha[0] * ha[0] * K, ha[1] * ha[1] * K, ha[2] * ha[2] * K

    @ti.func
    def product(self, t, dDs):
        ha = self.ha[t]
        return (self.hK[t] @ (dDs @ ha)).outer_product(ha)
