"""What a frame draws besides the solids: the constraints as clamps (app.run.clamps), round the
held nodes, out of the object only where they reach its outside, carried exactly as the constraint
carries its nodes, gone once released; hands instead of boxes (app.run.hands) on the held part's
free end; and the scene's props ([[props]]). A run's files of both: tests/test_cli_run.py."""
import numpy as np

from fissure.app.run.clamps import clamps
from fissure.sim.model.constraints import Constraint
from fissure.sim.model.mesh import box_bcc


def _bar():
    return box_bcc((0.4, 0.1, 0.1), (0.0, 0.2, 0.0), 0.05, 0.0, seed=0)


def test_a_clamp_boxes_the_held_end_and_stands_out_of_it_only_outside():
    mesh = _bar()
    grip = Constraint(type="fixed", region_min=(0.1, 0.0, -0.2), region_max=(0.3, 0.4, 0.2), name="grip")
    (clamp,) = clamps([grip], mesh)
    jaw = 0.2 * 0.1
    assert np.allclose(clamp.hi, [0.2 + jaw, 0.25 + jaw, 0.05 + jaw])
    held = mesh.X[mesh.X[:, 0] >= 0.1]
    assert np.allclose(clamp.lo, [held[:, 0].min(), 0.15 - jaw, -0.05 - jaw])  # no jaw into the bar


def test_a_kinematic_clamp_moves_as_its_nodes_and_goes_when_released():
    mesh = _bar()
    spin = Constraint(type="kinematic", region_min=(0.1, 0.0, -0.2), region_max=(0.3, 0.4, 0.2), name="twist",
                      velocity=(0.1, 0.0, 0.0), angular_velocity=(2.0, 0.0, 0.0), pivot=(0.0, 0.2, 0.0), until=0.5)
    (clamp,) = clamps([spin], mesh)
    at_rest = clamp.corners_at(0.0)
    t = 0.3
    a = 2.0 * t
    R = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    pivot = np.array([0.0, 0.2, 0.0])
    assert np.allclose(clamp.corners_at(t), pivot + [0.1 * t, 0, 0] + (at_rest - pivot) @ R.T)
    assert clamp.corners_at(0.6) is None


def test_a_prop_without_the_size_its_shape_needs_is_refused_naming_it(tmp_path):
    from pathlib import Path

    import pytest

    from fissure.app.errors import UserError
    from fissure.app.scene.load import load_scene

    text = (Path(__file__).parent / "data" / "tiny.toml").read_text()
    scene = tmp_path / "bad.toml"
    scene.write_text(text.replace("[camera]", '[[props]]\nshape = "box"\nsize = [0.1, 0.0, 0.3]\n\n[camera]'))
    with pytest.raises(UserError, match=r"props\[0\]\.size.*a box needs components 1, 2, 3 > 0"):
        load_scene(str(scene))


def _closed_volume(points, faces) -> tuple[float, bool]:
    """Signed volume and whether every edge is shared by exactly two triangles in opposite order."""
    a, b, c = (points[faces[:, i]] for i in range(3))
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    forward = {tuple(e) for e in edges.tolist()}
    closed = len(forward) == len(edges) and all((e[1], e[0]) in forward for e in forward)
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0), closed


def test_a_tube_is_a_closed_outward_cylinder():
    from fissure.app.run.hands import tube

    points, faces = tube((0.0, 0.0, 0.0), (0.0, 0.0, 0.3), 0.02, sides=64)
    volume, closed = _closed_volume(points, faces)
    assert closed and np.isclose(volume, np.pi * 0.02**2 * 0.3, rtol=2e-3)


def test_a_hand_grips_the_free_end_from_above_and_moves_as_its_constraint():
    """On the bar's held end (x >= 0.1 of [-0.2, 0.2]): the palm rests on the bar's top, the
    fingers reach over the end face (x = 0.2) and down it, nothing of the hand is inside the bar's
    held part but the fingers' surface touching it, and it moves and goes with the constraint."""
    mesh = _bar()
    grip = Constraint(type="kinematic", region_min=(0.1, 0.0, -0.2), region_max=(0.3, 0.4, 0.2), name="grip",
                      velocity=(0.2, 0.1, 0.0), until=0.5)
    (clamp,) = clamps([grip], mesh, style="hand")
    points, faces = clamp.hand
    volume, closed = _closed_volume(points, faces)
    assert closed and volume > 0  # closed boxes and tubes, outward
    top = mesh.X[:, 1].max()
    assert np.isclose(points[:, 1][points[:, 1] > top - 1e-9].min(), top)  # the palm's underside on the top
    assert points[:, 0].max() > 0.2 and points[:, 1].min() < top - 0.02  # over the end and down its face
    deep = (points[:, 0] < 0.2 - 1e-6) & (points[:, 1] < top - 1e-6) & (np.abs(points[:, 2]) < 0.05 - 1e-6)
    assert not deep.any()  # nothing sunk into the bar
    moved, same_faces = clamp.part_at(0.3)
    assert same_faces is faces and np.allclose(moved, points + [0.06, 0.03, 0.0])
    assert clamp.part_at(0.6) is None


def test_a_hand_falls_back_to_the_box_where_the_held_part_has_no_free_end():
    """A grip over the whole bar reaches its outside on both ends of every axis: no end to hold by."""
    whole = Constraint(type="fixed", region_min=(-1.0, -1.0, -1.0), region_max=(1.0, 1.0, 1.0), name="all")
    (clamp,) = clamps([whole], _bar(), style="hand")
    assert clamp.hand is None and len(clamp.part_at(0.0)[1]) == 12
