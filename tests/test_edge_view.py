"""The edge view of Mandal et al. 2022 Sec. 2: C from the six squared edge stretches (Theorem 2.1), and
nodal forces as a sum of six edge tensions."""
import edge_view
import numpy as np
import taichi as ti

from fissure.sim import fem
from fissure.sim.model.material import lame
from fissure.sim.terms.elastic import neohookean as snh

vec3, mat3 = ti.math.vec3, ti.math.mat3


def random_tets(n, seed):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 4, 3))
    vol = np.linalg.det(X[:, 1:] - X[:, :1])
    X[vol < 0, 1], X[vol < 0, 2] = X[vol < 0, 2], X[vol < 0, 1].copy()
    F = np.eye(3) + 0.3 * rng.normal(size=(n, 3, 3))
    x = np.einsum("nij,naj->nai", F, X) + rng.normal(size=(n, 1, 3))
    return X, x, F


def test_C_from_edge_lengths_equals_FtF():
    X, x, F = random_tets(25, 0)
    for Xt, xt, Ft in zip(X, x, F):
        lengths = np.linalg.norm(edge_view.rest_edge_vectors(xt), axis=1)
        assert np.allclose(edge_view.C_from_edge_lengths(Xt, lengths), Ft.T @ Ft, rtol=1e-10, atol=1e-10)


@ti.kernel
def _tet_forces(X: ti.types.ndarray(dtype=vec3, ndim=2), x: ti.types.ndarray(dtype=vec3, ndim=2),
                f: ti.types.ndarray(dtype=vec3, ndim=2), P_out: ti.types.ndarray(dtype=mat3, ndim=1),
                mu: float, lam: float):
    for t in range(X.shape[0]):
        Dm = fem.deformation_gradient(X[t, 0], X[t, 1], X[t, 2], X[t, 3], ti.Matrix.identity(float, 3))
        Binv = Dm.inverse()
        F = fem.deformation_gradient(x[t, 0], x[t, 1], x[t, 2], x[t, 3], Binv)
        P = snh.snh_pk1(F, mu, lam)
        P_out[t] = P
        vol = Dm.determinant() / 6.0
        b = fem.shape_gradients(Binv)
        for a in ti.static(range(4)):
            f[t, a] = -vol * (P @ b[a])


def test_nodal_forces_are_six_edge_tensions():
    X, x, _ = random_tets(25, 1)
    mu, lam = lame(1e7, 0.3)
    f = np.zeros_like(X)
    P = np.zeros((len(X), 3, 3))
    _tet_forces(X, x, f, P, mu, lam)
    assert np.abs(f).max() > 1e5  # real forces, not a trivial zero
    for t in range(len(X)):
        Dm = (X[t, 1:] - X[t, :1]).T
        F = (x[t, 1:] - x[t, :1]).T @ np.linalg.inv(Dm)
        S = np.linalg.solve(F, P[t])  # second Piola-Kirchhoff
        tau = edge_view.edge_tensions(X[t], x[t], S, np.linalg.det(Dm) / 6.0)
        assert np.allclose(edge_view.forces_from_tensions(x[t], tau), f[t], rtol=1e-8, atol=1e-8 * np.abs(f[t]).max())
