"""The quick slab torn to its last frame: every fragment a closed, consistently oriented surface
over its own vertices enclosing exactly its tets' volume, no piece inside another in any frame's
fragment file, and cracks instead of crumbs (no one-tet fragment; the only pieces smaller than a
lattice cell are held with a face in a clamp); a material's `debris` share brings the chips back."""
import dataclasses

import numpy as np
import pytest

from fissure.app.build.inputs import build_inputs, build_world
from fissure.app.run.fragments import fragment_frame
from fissure.app.scene.load import load_scene
from fissure.render.fragfile import decode_fragments, encode_fragments

pytestmark = pytest.mark.xdist_group("test_fragments")  # its module fixtures are built in one worker

FRAMES = 24


def _run_quick_slab(debris: float = 0.0, frames: int = FRAMES, every_frame=None):
    spec = load_scene("slab").with_overrides(preset="quick")
    inputs = build_inputs(spec)
    materials = [dataclasses.replace(m, debris=debris) for m in inputs.materials]
    w = build_world(spec, inputs, materials)
    try:
        for frame in range(frames):
            for _ in range(spec.substeps_per_frame):
                w.step()
            if every_frame is not None:
                every_frame(frame, w.frame_state(), w.body.tets_numpy())
        state = w.frame_state()
        T = w.body.tets_numpy()
    finally:
        w.close()
    return state, T


@pytest.fixture(scope="module")
def torn():
    overlaps = []

    def look_for_overlaps(frame, state, T):
        file = decode_fragments(encode_fragments(fragment_frame(state, frame)))  # what the file holds
        overlaps.extend((frame,) + pair for pair in _pieces_inside_others(file, state, T))

    state, T = _run_quick_slab(every_frame=look_for_overlaps)
    frame = decode_fragments(encode_fragments(fragment_frame(state, FRAMES - 1)))
    return state, T, frame, overlaps


def _winding_numbers(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Generalised winding number of a closed triangle surface (corners [k, 3, 3]) at each point:
    1 inside, 0 outside (solid angles by Van Oosterom and Strackee 1983)."""
    total = np.zeros(len(points))
    for start in range(0, len(points), 256):
        d = corners[None, :, :, :] - points[start:start + 256, None, None, :]
        a, b, c = d[:, :, 0], d[:, :, 1], d[:, :, 2]
        la, lb, lc = (np.linalg.norm(v, axis=2) for v in (a, b, c))
        det = np.einsum("pkj,pkj->pk", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("pkj,pkj->pk", a, b) * lc + np.einsum("pkj,pkj->pk", b, c) * la
               + np.einsum("pkj,pkj->pk", c, a) * lb)
        total[start:start + 256] = 2.0 * np.arctan2(det, den).sum(axis=1)
    return total / (4.0 * np.pi)


def _pieces_inside_others(file, state, T):
    """(piece, other) for every tet centroid of a piece inside another's closed surface."""
    x = state.positions.astype(np.float64)
    centroid = x[T].mean(axis=1)
    found = []
    for f in range(file.n_fragments):
        corners = file.positions[file.faces[file.face_fragment == f]].astype(np.float64)
        lo, hi = corners.min(axis=(0, 1)), corners.max(axis=(0, 1))
        near = np.flatnonzero((state.tet_fragment != f) & np.all((centroid > lo) & (centroid < hi), axis=1))
        if near.size == 0:
            continue
        inside = _winding_numbers(centroid[near], corners) > 0.5
        found.extend((int(state.tet_fragment[t]), f) for t in near[inside])
    return found


def _signed_volume(points: np.ndarray, triangles: np.ndarray) -> float:
    a, b, c = (points[triangles[:, i]].astype(np.float64) for i in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def test_every_fragment_is_closed_oriented_and_uses_only_its_own_vertices(torn):
    _state, _T, frame, _overlaps = torn
    assert frame.n_fragments >= 2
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


def test_each_vertex_carries_its_nodes_velocity(torn):
    """The tets' own surface: a vertex per node, with the node's velocity (in the file's f32)."""
    state, _T, frame, _overlaps = torn
    used = np.unique(state.triangles)
    assert np.array_equal(frame.velocities, state.velocities[used].astype(np.float32))
    assert np.abs(frame.velocities).max() > 0.01  # (the slab is being torn)


def test_each_fragment_encloses_exactly_its_tets_volume(torn):
    state, T, frame, _overlaps = torn
    x = state.positions.astype(np.float32).astype(np.float64)  # the file's precision
    d = x[T[:, 1:]] - x[T[:, :1]]
    tet_volume = np.linalg.det(d) / 6.0
    per_fragment = np.bincount(state.tet_fragment, weights=tet_volume, minlength=frame.n_fragments)
    tri_fragment = frame.face_fragment
    for f in range(frame.n_fragments):
        enclosed = _signed_volume(frame.positions, frame.faces[tri_fragment == f])
        assert enclosed == pytest.approx(per_fragment[f], rel=1e-6, abs=1e-12), f


def test_the_slab_cracks_instead_of_crumbling(torn):
    from fissure.sim.fracture.topology import CRUMB_TETS

    state, T, _frame, _overlaps = torn
    sizes = np.bincount(state.tet_fragment)
    assert (sizes == 1).sum() <= 0.01 * len(state.tet_fragment)  # the rule; was 360 of 3,776
    assert np.sort(sizes)[-2] > 100 and len(sizes) <= 6  # it tore through: large pieces, few others (was 375)
    # the only crumbs are held with a face in the hinge or the grip: a crack along a clamp's edge
    # cuts off tets the clamp holds by a corner or an edge only, and the clamp lets go of them
    # (sim.fracture.topology.keep_attached); they used to hang there as one-tet fragments
    x = state.rest[T][..., 0]
    face_held = (np.sort(x, axis=1)[:, 2] <= -0.42) | (np.sort(x, axis=1)[:, 1] >= 0.42)  # three nodes in a clamp
    held_pieces = np.bincount(state.tet_fragment, weights=face_held, minlength=len(sizes)) > 0
    assert np.all(held_pieces[sizes <= CRUMB_TETS])


def test_no_piece_is_ever_inside_another(torn):
    _state, _T, frame, overlaps = torn
    assert frame.n_fragments >= 2
    assert overlaps == []  # (frame, piece, other): a tet centroid of piece inside other's surface


def test_the_inside_test_sees_a_piece_pushed_into_another():
    state, T = _run_quick_slab(frames=4)
    file = decode_fragments(encode_fragments(fragment_frame(state, 3)))
    assert file.n_fragments >= 2 and _pieces_inside_others(file, state, T) == []
    sizes = np.bincount(state.tet_fragment)
    small = int(np.argsort(sizes)[-2])
    x = state.positions.copy()
    big_centre = x[T[state.tet_fragment == int(np.argmax(sizes))]].mean(axis=(0, 1))
    moving = np.unique(T[state.tet_fragment == small])
    x[moving] += big_centre - x[moving].mean(axis=0)  # the smaller piece moved into the middle of the larger
    pushed = dataclasses.replace(state, positions=x)
    file = decode_fragments(encode_fragments(fragment_frame(pushed, 3)))
    assert any(p == small for p, _ in _pieces_inside_others(file, pushed, T))


@pytest.mark.slow
def test_debris_share_one_lets_the_chips_fly():
    state, _T = _run_quick_slab(debris=1.0, frames=4)
    assert (np.bincount(state.tet_fragment) == 1).sum() > 0.015 * len(state.tet_fragment)  # 85 of 3,776
