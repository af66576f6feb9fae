"""The fibre term (Mandal et al. 2022 suppl. eq. 7, Kim, de Goes & Iben 2019): I4 from the six
edge lengths (suppl. Theorem 2.2), stress and Hessian by finite differences, PSD after projection,
rotation invariance, inversion, and the stiffness of a block pulled along and across its fibres."""
import edge_view
import numpy as np
import pytest
import taichi as ti
from helpers import crack_measures

from fissure.sim.terms.elastic import fibre

mat3, vec3 = ti.math.mat3, ti.math.vec3
K = 2.5e6  # fibre_stiffness * mu


@ti.kernel
def _evaluate(F: ti.types.ndarray(dtype=mat3, ndim=1), a: ti.types.ndarray(dtype=vec3, ndim=1),
              psi: ti.types.ndarray(ndim=1), P: ti.types.ndarray(dtype=mat3, ndim=1),
              Kf: ti.types.ndarray(dtype=mat3, ndim=1), sign: ti.types.ndarray(ndim=1), k: float, project: ti.i32):
    for i in F:
        psi[i] = fibre.fibre_energy(F[i], a[i], k)
        P[i] = fibre.fibre_pk1(F[i], a[i], k)
        Kf[i] = fibre.fibre_stiffness_matrix(F[i], a[i], k, project != 0)
        sign[i] = fibre.fibre_sign(F[i], a[i])


def evaluate(F, a, project=False):
    F = np.ascontiguousarray(F, dtype=np.float64)
    a = np.ascontiguousarray(np.broadcast_to(a, (len(F), 3)), dtype=np.float64)
    psi, sign = np.zeros(len(F)), np.zeros(len(F))
    P, Kf = np.zeros_like(F), np.zeros_like(F)
    _evaluate(F, a, psi, P, Kf, sign, K, int(project))
    return psi, P, Kf, sign


def hessian_apply(Kf, a, dF):
    """dP = K (dF a) a^T."""
    return np.einsum("nij,nj,nk->nik", Kf, np.einsum("nij,nj->ni", dF, a), a)


def random_cases(n, seed, inverted=0):
    rng = np.random.default_rng(seed)
    F = np.eye(3) + 0.4 * rng.normal(size=(n, 3, 3))
    F[np.linalg.det(F) < 0, :, 0] *= -1
    F[:inverted, :, 0] *= -1
    a = rng.normal(size=(n, 3))
    return F, a / np.linalg.norm(a, axis=1, keepdims=True)


def polar_stretch(F):
    U, s, Vt = np.linalg.svd(F)
    return Vt.T @ np.diag(s) @ Vt


def test_I4_from_the_six_edge_lengths_is_the_polar_stretch_of_F():
    """Theorem 2.2 of the supplement, via S = C(edge lengths)^(1/2) (tests.edge_view explains why
    its eq. 9-11, linear in S, do not hold)."""
    rng = np.random.default_rng(0)
    F_all, a_all = random_cases(30, 1)
    for F, a in zip(F_all, a_all):
        X = rng.normal(size=(4, 3))
        if np.linalg.det((X[1:] - X[0]).T) < 0:
            X[[1, 2]] = X[[2, 1]]
        x = X @ F.T
        lengths = np.linalg.norm(edge_view.rest_edge_vectors(x), axis=1)
        S = edge_view.S_from_edge_lengths(X, lengths)
        assert np.allclose(S, polar_stretch(F), rtol=1e-9, atol=1e-9)
        assert a @ S @ a == pytest.approx(a @ polar_stretch(F) @ a, rel=1e-9, abs=1e-12)
    # eq. 9 of the supplement (edge stretch = S : Q^(1/2)) fails already for one edge along x
    F = np.array([[1.0, 0.3, 0.0], [0.2, 1.1, 0.0], [0.0, 0.0, 0.9]])
    S = polar_stretch(F)
    assert abs(np.linalg.norm(F @ [1.0, 0.0, 0.0]) - S[0, 0]) > 1e-3


def test_stress_is_the_energy_gradient_and_the_hessian_its_derivative():
    F, a = random_cases(40, 2, inverted=10)
    psi, P, Kf, _ = evaluate(F, a)
    dF = np.random.default_rng(3).normal(size=F.shape)
    h = 1e-6
    psi_p, P_p, _, s_p = evaluate(F + h * dF, a)
    psi_m, P_m, _, s_m = evaluate(F - h * dF, a)
    same = s_p == s_m  # sign(I4) constant across the stencil (it is, away from I4 = 0)
    assert same.sum() >= 38
    fd = (psi_p - psi_m) / (2 * h)
    assert np.allclose(np.einsum("nij,nij->n", P, dF)[same], fd[same], rtol=1e-6, atol=1e-6 * np.abs(fd).max())
    fdP = (P_p - P_m) / (2 * h)
    dP = hessian_apply(Kf, a, dF)
    assert np.abs(dP - fdP)[same].max() < 1e-5 * np.abs(fdP).max()


def test_projected_hessian_is_positive_semidefinite_and_exact_where_it_already_was():
    F, a = random_cases(60, 4, inverted=15)
    _, _, Kp, _ = evaluate(F, a, project=True)
    _, _, Ku, _ = evaluate(F, a, project=False)
    eig_p = np.linalg.eigvalsh(0.5 * (Kp + Kp.transpose(0, 2, 1)))
    eig_u = np.linalg.eigvalsh(0.5 * (Ku + Ku.transpose(0, 2, 1)))
    assert (eig_u < -1e-6 * K).any()  # compressed fibres: the exact Hessian is indefinite
    assert eig_p.min() >= -1e-9 * K
    definite = eig_u.min(axis=1) >= 0
    assert definite.any() and np.allclose(Kp[definite], Ku[definite])
    # the 9x9 Hessian K (x) a a^T has the same spectrum as K, times |a|^2 = 1, plus zeros
    H = np.einsum("ij,kl->ikjl", Kp[0], np.outer(a[0], a[0])).reshape(9, 9)
    assert np.allclose(np.sort(np.linalg.eigvalsh(H))[-3:], np.sort(eig_p[0]), atol=1e-6 * K)


def test_energy_is_rotation_invariant_and_resists_fibre_inversion():
    F, a = random_cases(20, 5, inverted=5)
    rng = np.random.default_rng(6)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    Q *= np.sign(np.linalg.det(Q))
    psi, P, _, _ = evaluate(F, a)
    psi_r, P_r, _, _ = evaluate(np.einsum("ij,njk->nik", Q, F), a)
    assert np.allclose(psi_r, psi, rtol=1e-10, atol=1e-6)
    assert np.allclose(P_r, np.einsum("ij,njk->nik", Q, P), rtol=1e-9, atol=1e-3)
    # a fibre squashed through itself (F a = -a/2, det F < 0) is inverted: I4 < 0, and the energy
    # is that of stretching it from -1/2 to 1, not of compressing it to 1/2 as a sign-blind
    # sqrt(I5) - 1 would say; a tet inverted across the fibre leaves the fibre alone
    e = np.array([1.0, 0.0, 0.0])
    psi, _, _, sign = evaluate(np.diag([-0.5, 1.0, 1.0])[None], e)
    assert sign[0] == -1.0 and psi[0] == pytest.approx(0.5 * K * 1.5**2)
    psi, _, _, sign = evaluate(np.diag([1.0, -0.5, 1.0])[None], e)
    assert sign[0] == 1.0 and psi[0] == pytest.approx(0.0, abs=1e-9 * K)


# -- through the solver ---------------------------------------------------------------------------

def _pulled_plate(strength_across, seed=0):
    """A plate 0.8 x 0.025 x 0.2 m with fibres in its plane at 45 degrees to the pull, gripped at
    both ends (8 cm each) and pulled apart slowly, with a 4 cm notch across the pull in the middle
    of one long edge; runs until it is in two pieces (at most 250 steps). Returns the crack faces
    (rest positions), the fibre and the run's World."""
    from fissure.sim.model.material import Material
    from fissure.sim.model.mesh import box_bcc
    from fissure.sim.solver import SolverSettings
    from fissure.sim.terms.registry import GroundSettings
    from fissure.sim.world import Constraint, FractureSettings, World

    size = (0.8, 0.025, 0.2)
    mesh = box_bcc(size, (0.0, 0.0, 0.0), 0.025, 0.15, seed=seed + 1)
    fibre = np.array([1.0, 0.0, 1.0]) / np.sqrt(2.0)
    mesh.tet_fibre = np.tile(fibre, (mesh.n_tets, 1))
    across = strength_across if strength_across is not None else 1e5
    mat = Material(E=1e7, nu=0.3, density=1e3, strength=10 * across if strength_across else across,
                   strength_across=strength_across, fibre_stiffness=1.0)
    v = 0.02
    grips = [Constraint("kinematic", (-1, -1, -1), (-0.32, 1, 1), velocity=(-v, 0, 0)),
             Constraint("kinematic", (0.32, -1, -1), (1, 1, 1), velocity=(v, 0, 0))]
    w = World(mesh, [mat], grips, SolverSettings(gravity=(0, 0, 0)), FractureSettings(True), seed=seed,
              terms={"ground": GroundSettings(enabled=False)})
    X, E = mesh.X, w.graph.edges
    crosses = X[E[:, 0], 0] * X[E[:, 1], 0] < 0
    w.cut(crosses & (0.5 * (X[E[:, 0], 2] + X[E[:, 1], 2]) > size[2] / 2 - 0.04))
    for step in range(250):
        w.step()
        if step % 10 == 9:
            pieces = np.sort(np.bincount(w.frame_state().tet_fragment))[::-1]
            if len(pieces) > 1 and pieces[1] > 0.25 * mesh.n_tets:
                break
    state = w.frame_state()
    assert pieces[1] > 0.25 * mesh.n_tets, "the plate did not come apart"
    w.close()
    return state.rest[state.triangles[state.crack]], fibre


def _crack_measures(tri, fibre, grips_at=0.28):
    """The angle (degrees) between the pull (x) and the crack's main direction in the plate's
    plane (the principal axis of its area-weighted face centres, away from the grips), and the
    share of crack area whose normal lies within 20 degrees of the fibres' plane."""
    return crack_measures(tri, fibre, keep=np.abs(tri.mean(axis=1)[:, 0]) < grips_at)


@pytest.mark.slow  # 20-26 s; the anisotropic slab's split along its fibres (test_scenes_metals.py) stays in the fast tier
def test_a_plate_pulled_at_45_degrees_to_its_fibres_cracks_along_them():
    """Ten times weaker across its fibres, the plate splits along them (sim.model.strength): its crack
    runs nearer the fibres' direction (45 degrees to the pull) than across the pull (90), by a
    clear margin, and most of its faces lie in the fibres' plane; with the same fibres but one
    strength in every direction it runs across the pull. (Over seeds 0-3: 44-59 degrees with
    the weak fibres, 80-88 without; the crack band bends towards across the pull.)"""
    tri, fibre = _pulled_plate(strength_across=1e5)
    angle, share = _crack_measures(tri, fibre)
    assert abs(angle - 45.0) + 10.0 < abs(angle - 90.0) and share > 0.6, (angle, share)
    tri, fibre = _pulled_plate(strength_across=None)
    angle, share = _crack_measures(tri, fibre)
    assert abs(angle - 90.0) + 10.0 < abs(angle - 45.0) and share < 0.4, (angle, share)


def test_strength_law_meets_the_along_the_fibres_condition():
    from fissure.sim.model.strength import strength_at_angle

    beta = np.radians(np.linspace(0.0, 90.0, 91))
    s = strength_at_angle(10.0, 1.0, 8.0, np.cos(beta))
    assert s[0] == pytest.approx(10.0) and s[-1] == pytest.approx(1.0)
    assert np.all(np.diff(s) < 0)  # monotone from along to across
    psi = np.radians(np.arange(20, 90, 5))
    # a face across a pull at psi to the fibres must hold more than s_c / sin^2 psi (possible
    # only beyond asin(sqrt(s_c / s_a)) = 18.4 degrees: nearer the fibres, they break across)
    assert np.all(strength_at_angle(10.0, 1.0, 8.0, np.cos(psi)) > 1.0 / np.sin(psi) ** 2)
    # the most loaded face relative to its strength, pulled at 45 degrees: within 6 degrees of the fibres
    ratio = np.cos(beta - np.radians(45.0)) ** 2 / s
    assert abs(np.degrees(beta[np.argmax(ratio)]) - 90.0) <= 6.0


def _fibre_material(**kw):
    from fissure.sim.model.material import Material

    return Material(**{"E": 1e6, "nu": 0.3, "density": 1e3, "strength": 1e9, "fibre_stiffness": 3.0, **kw})


def test_fibre_world_gradient_and_hessian_product_by_finite_differences():
    from simkit import fixed_end, potential_derivatives, world

    size = (0.4, 0.1, 0.1)
    with world(size, material=_fibre_material(), constraints=[fixed_end(size)], fibre=(1.0, 1.0, 0.0)) as w:
        slope, fd_slope, Hd, fd, x = potential_derivatives(w, seed=7)
        fibre_part = w.solver.elastic_energy()
        assert slope == pytest.approx(fd_slope, rel=1e-6)
        assert np.abs(Hd - fd).max() < 1e-6 * np.abs(fd).max()
    with world(size, material=_fibre_material(fibre_stiffness=0.0), constraints=[fixed_end(size)]) as iso:
        iso.solver.begin_step(0.0)
        iso.body.set_positions(x)
        assert fibre_part > 1.05 * iso.solver.elastic_energy()  # the fibre term adds its energy


def _stretched_energy(fibre_direction, strain=1e-3):
    """Elastic energy of a bar whose end faces are clamped at a uniform axial strain (x), solved
    statically (negligible mass). With nu = 0 the uniaxial state has no lateral stress, so the
    clamps do not disturb it and E_eff = 2 W / (strain^2 V) exactly for a linear material."""
    from simkit import world

    from fissure.sim.model.body import FIXED

    size = (0.4, 0.1, 0.1)
    mat = _fibre_material(nu=0.0, density=1e-3)
    with world(size, material=mat, fibre=fibre_direction, cg_tol=1e-10, newton_tol=1e-10, newton_max_iters=20) as w:
        X = w.mesh.X
        ends = np.abs(X[:, 0]) > 0.2 - 1e-9
        w.body.set_bc(np.where(ends, FIXED, 0).astype(np.int32), np.zeros_like(X), np.full(len(X), np.inf))
        x = X.copy()
        x[ends, 0] *= 1.0 + strain
        w.body.set_positions(x)
        for _ in range(2):
            w.step()
        interior = w.body.nodes_numpy()["x"][~ends]
        assert np.abs(interior[:, 0] - X[~ends, 0] * (1 + strain)).max() < 1e-3 * strain * 0.2  # it moved
        return w.solver.elastic_energy(), np.prod(size), mat


def test_a_bar_pulled_along_its_fibres_is_stiffer_by_the_analytic_ratio():
    along, V, mat = _stretched_energy((1.0, 0.0, 0.0))
    across, _, _ = _stretched_energy((0.0, 1.0, 0.0))
    strain = 1e-3
    mu = mat.E / 2.0  # nu = 0
    E_across = 2 * across / (strain**2 * V)
    E_along = 2 * along / (strain**2 * V)
    assert E_across == pytest.approx(mat.E, rel=0.02)  # fibres across the pull do not resist it
    assert E_along / E_across == pytest.approx((mat.E + mat.fibre_stiffness * mu) / mat.E, rel=0.02)  # 2.5


def test_fibre_fields_from_a_scene_and_from_mesh_cell_data(tmp_path):
    """uniform / radial / circumferential directions per tet, `mesh` from the file's `fibre` cell
    data, and a mesh file without it refused with one line naming the object."""
    import meshio

    from fissure.app.build.inputs import build_mesh
    from fissure.app.errors import UserError
    from fissure.app.scene.load import load_scene
    from fissure.sim.model.mesh import box_bcc

    cube = box_bcc((0.2, 0.2, 0.2), (0.0, 0.0, 0.0), 0.1, 0.0)
    rng = np.random.default_rng(0)
    vectors = rng.normal(size=(cube.n_tets, 3))
    meshio.write(tmp_path / "grain.vtu", meshio.Mesh(cube.X, [("tetra", cube.T)], cell_data={"fibre": [vectors]}))
    meshio.write(tmp_path / "plain.vtu", meshio.Mesh(cube.X, [("tetra", cube.T)]))
    scene = """
[materials.wood]
E = 1e8
nu = 0.3
density = 600
strength = 2e6
fibre_stiffness = 4

[[objects]]
material = "wood"
size = [0.4, 0.2, 0.2]
cell_size = 0.1
center = [1.0, 0.0, 0.0]
fibre = { field = "circumferential", axis = [1, 0, 0] }

[[objects]]
material = "wood"
mesh = "MESH"
fibre = { field = "mesh" }
"""
    (tmp_path / "wood.toml").write_text(scene.replace("MESH", "grain.vtu"))
    mesh, _ = build_mesh(load_scene(str(tmp_path / "wood.toml")))
    a = mesh.tet_fibre
    assert np.allclose(np.linalg.norm(a, axis=1), 1.0)
    first = mesh.tet_material == 0
    n_box = mesh.n_tets - cube.n_tets
    ring, c = a[:n_box], mesh.centroids()[:n_box] - [1.0, 0.0, 0.0]
    assert np.abs(ring[:, 0]).max() < 1e-12  # around the x axis: no axial part ...
    assert np.abs(np.einsum("ij,ij->i", ring[:, 1:], c[:, 1:])).max() < 1e-9  # ... and no radial part
    assert np.allclose(a[n_box:], vectors / np.linalg.norm(vectors, axis=1, keepdims=True))
    assert first.all()
    (tmp_path / "wood.toml").write_text(scene.replace("MESH", "plain.vtu"))
    with pytest.raises(UserError, match=r"^objects\[1\] \(object1\): .*plain.vtu: fibre field \"mesh\" needs a `fibre` "
                                        r"cell-data vector per tet in the file$"):
        build_mesh(load_scene(str(tmp_path / "wood.toml")))
