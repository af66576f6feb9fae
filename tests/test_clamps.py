"""What a frame draws besides the solids: the constraints as clamps (app.run.clamps), round the
held nodes, out of the object only where they reach its outside, carried exactly as the constraint
carries its nodes, gone once released, not drawn with `[render] clamps = false`; and the scene's
props ([[props]]), where the scene puts them. Both are written after the colliders."""
import numpy as np

from app.run.clamps import Clamp, clamps
from sim.model.constraints import Constraint
from sim.model.mesh import box_bcc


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


PROPS = """
[[props]]
name = "stand"
shape = "box"
size = [0.1, 0.2, 0.3]
center = [0.0, -0.1, 0.0]
rotation = [0.0, 90.0, 0.0]
"""


def test_a_run_draws_its_props_then_its_clamps_and_neither_takes_part(tmp_path):
    """The tiny bar with a prop and its two constraints' clamps, against it with neither: the
    colliders' files hold the prop where the scene puts it, then a clamp per constraint; the run
    without them writes none; the simulation is the same."""
    import json
    from pathlib import Path

    from render.fragfile import read_fragments
    from tests.helpers import run_fissure

    text = (Path(__file__).parent / "data" / "tiny.toml").read_text()
    runs = {}
    for label, extra, clamps in (("drawn", PROPS, "true"), ("bare", "", "false")):
        scene = tmp_path / f"bar_{label}.toml"
        scene.write_text(text.replace("[camera]", extra + "\n[camera]") + f"clamps = {clamps}\n")
        done = run_fissure("run", scene, "--frames", "2", "--quiet", "--out", tmp_path / label)
        assert done.returncode == 0, done.stderr
        runs[label] = tmp_path / label
    assert not (runs["bare"] / "colliders").exists()  # the tiny bar has no colliders
    frame = read_fragments(runs["drawn"] / "colliders" / "0001.ply")
    stand = frame.positions[frame.fragment == 0].astype(np.float64)  # no colliders: the prop first
    assert np.allclose(stand.min(axis=0), [-0.15, -0.2, -0.05], atol=1e-6)  # turned 90 degrees about y
    assert np.allclose(stand.max(axis=0), [0.15, 0.0, 0.05], atol=1e-6)
    assert sorted(set(frame.fragment.tolist())) == [0, 1, 2]  # then the hinge's clamp and the grip's
    assert len(frame.faces) == 3 * 12
    drawn, bare = (json.loads((runs[k] / "summary.json").read_text()) for k in ("drawn", "bare"))
    assert drawn["per_frame"][-1]["broken_edges"] == bare["per_frame"][-1]["broken_edges"]
    assert drawn["newton_iters"] == bare["newton_iters"] and drawn["cg_iters"] == bare["cg_iters"]


def test_a_prop_without_the_size_its_shape_needs_is_one_line(tmp_path):
    from pathlib import Path

    from tests.helpers import run_fissure

    text = (Path(__file__).parent / "data" / "tiny.toml").read_text()
    scene = tmp_path / "bad.toml"
    scene.write_text(text.replace("[camera]", PROPS.replace("[0.1, 0.2, 0.3]", "[0.1, 0.0, 0.3]") + "\n[camera]"))
    done = run_fissure("check", scene)
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0 and "props[0].size" in done.stderr and "Traceback" not in done.stderr
