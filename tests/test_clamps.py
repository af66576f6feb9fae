"""What a frame draws besides the solids: the constraints as clamps (app.run.clamps), round the
held nodes, out of the object only where they reach its outside, carried exactly as the constraint
carries its nodes, gone once released; and the scene's props ([[props]]). A run's files of both:
tests/test_cli_run.py."""
import numpy as np

from fissure.app.run.clamps import Clamp, clamps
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
