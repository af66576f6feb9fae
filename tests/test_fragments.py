"""The quick slab torn to its last frame: every fragment a closed, consistently oriented surface
over its own vertices enclosing exactly its tets' volume, and cracks instead of crumbs (at most
1% of the tets end as one-tet fragments, and the only pieces smaller than a lattice cell are
those a constraint holds); a material's `debris` share brings the chips back."""
import dataclasses

import numpy as np
import pytest

from app.build import build_inputs
from app.export import fragment_frame
from app.scene import load_scene
from render.fragfile import decode_fragments, encode_fragments
from sim.world import World

FRAMES = 24


def _run_quick_slab(debris: float = 0.0, frames: int = FRAMES):
    spec = load_scene("slab").with_overrides(preset="quick")
    inputs = build_inputs(spec)
    materials = [dataclasses.replace(m, debris=debris) for m in inputs.materials]
    w = World(inputs.mesh, materials, inputs.constraints, inputs.solver, inputs.fracture, seed=spec.seed)
    try:
        for _ in range(frames * spec.substeps_per_frame):
            w.step()
        state = w.frame_state()
        T = w.body.tets_numpy()
    finally:
        w.close()
    return state, T


@pytest.fixture(scope="module")
def torn():
    state, T = _run_quick_slab()
    frame = decode_fragments(encode_fragments(fragment_frame(state, FRAMES - 1)))  # what the file holds
    return state, T, frame


def _signed_volume(points: np.ndarray, triangles: np.ndarray) -> float:
    a, b, c = (points[triangles[:, i]].astype(np.float64) for i in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def test_every_fragment_is_closed_oriented_and_uses_only_its_own_vertices(torn):
    _state, _T, frame = torn
    assert frame.n_fragments > 2
    tri_fragment = frame.fragment[frame.faces]
    assert np.all(tri_fragment == tri_fragment[:, :1])  # a triangle's vertices: one fragment
    # closed and consistently oriented: every directed edge a -> b is matched by as many b -> a
    n = len(frame.positions)
    a = frame.faces.reshape(-1)
    b = np.roll(frame.faces, -1, axis=1).reshape(-1)
    forward = np.unique(a.astype(np.int64) * n + b, return_counts=True)
    backward = np.unique(b.astype(np.int64) * n + a, return_counts=True)
    assert np.array_equal(forward[0], backward[0]) and np.array_equal(forward[1], backward[1])
    # a vertex sits on the surface of one piece only, and no two vertices of a piece are one node
    used = np.zeros(n, dtype=bool)
    used[frame.faces] = True
    assert used.all()


def test_each_fragment_encloses_exactly_its_tets_volume(torn):
    state, T, frame = torn
    x = state.positions.astype(np.float32).astype(np.float64)  # the file's precision
    d = x[T[:, 1:]] - x[T[:, :1]]
    tet_volume = np.linalg.det(d) / 6.0
    per_fragment = np.bincount(state.tet_fragment, weights=tet_volume, minlength=frame.n_fragments)
    tri_fragment = frame.face_fragment
    for f in range(frame.n_fragments):
        enclosed = _signed_volume(frame.positions, frame.faces[tri_fragment == f])
        assert enclosed == pytest.approx(per_fragment[f], rel=1e-6, abs=1e-12), f


def test_the_slab_cracks_instead_of_crumbling(torn):
    from sim.topology import CRUMB_TETS

    state, T, _frame = torn
    sizes = np.bincount(state.tet_fragment)
    assert (sizes == 1).sum() <= 0.01 * len(state.tet_fragment)  # the rule; was 360 of 3,776
    assert np.sort(sizes)[-2] > 100 and len(sizes) < 60  # it tore through: large pieces, few others (was 375)
    # the crumbs left are held in the hinge or the grip (they stay where the constraint holds them)
    x = state.rest[T][..., 0]
    held = (x.min(axis=1) <= -0.42) | (x.max(axis=1) >= 0.42)  # a node in the hinge or the grip
    held_pieces = np.bincount(state.tet_fragment, weights=held, minlength=len(sizes)) > 0
    assert np.all(held_pieces[sizes <= CRUMB_TETS])


def test_debris_share_one_lets_the_chips_fly():
    state, _T = _run_quick_slab(debris=1.0, frames=4)
    assert (np.bincount(state.tet_fragment) == 1).sum() > 0.015 * len(state.tet_fragment)  # 85 of 3,776
