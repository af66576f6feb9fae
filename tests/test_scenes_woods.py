"""The wood scenes of Mandal et al. 2022 Table 2: each run as `fissure run` runs it (small
preset, few frames), and the behaviour it is meant to show measured from its outputs."""
import json

import numpy as np
import pytest


def _main_fragment_of_rest_region(frame, lo, hi):
    """The fragment that most vertices whose rest position lies in the box [lo, hi] belong to,
    and the share of those vertices it holds."""
    inside = np.all((frame.rest >= lo) & (frame.rest <= hi), axis=1)
    counts = np.bincount(frame.fragment[inside])
    return int(counts.argmax()), counts.max() / counts.sum()


HOLD = ((-0.4, 0.1, -0.2), (-0.25, 0.5, 0.2))  # tube.toml's constraints' regions
TWIST = ((0.25, 0.1, -0.2), (0.4, 0.5, 0.2))
TUBE_AXIS_YZ = np.array([0.3, 0.0])  # the tube's axis: along x through y = 0.3, z = 0


def _crack_normal_in_tube_frame(frame, piece):
    """The main direction of the crack faces' normals of `piece` (rest positions), in each face's
    own frame (axial, radial, tangential): the eigenvector of the largest eigenvalue of the
    area-weighted normal tensor sum a n n^T. One face's normal says little (a crack through tets
    zig-zags: a circumferential tear's faces lean 50 degrees off the axis on average), their
    tensor says which way the surface as a whole faces. Tangential = +x cross radial, the
    direction a right-handed turn about +x moves the wall."""
    sel = (frame.face_crack == 1) & (frame.face_fragment == piece)
    tri = frame.rest[frame.faces[sel]].astype(np.float64)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(n, axis=1)
    n /= 2 * area[:, None]
    radial = tri.mean(axis=1)[:, 1:] - TUBE_AXIS_YZ
    radial /= np.linalg.norm(radial, axis=1)[:, None]
    local = np.column_stack([n[:, 0], (n[:, 1:] * radial).sum(axis=1), n[:, 2] * radial[:, 0] - n[:, 1] * radial[:, 1]])
    main = np.linalg.eigh((local.T * area) @ local)[1][:, -1]
    return main * np.sign(main[0])


@pytest.mark.xdist_group("golden_tube")
def test_tube_twisted_until_it_tears_comes_apart_along_a_helix(golden_run):
    """The tube held at its left end and twisted at its right about its axis: the twist loads
    its wall in shear, whose largest tension is at 45 degrees to the axis, so the brittle wall
    tears along a helix. By the golden preset's last frame the held end and the twisted end are
    in different pieces, each most of one end, the crack faces between them face (as a whole)
    between 25 and 65 degrees off the axis, leaning the way the twist's sense makes them (the
    tension of a right-handed twist about +x is along +x plus the tangential direction), the
    held end has not moved and the twisted end is exactly where its grip turned it."""
    from fissure.app.scene.load import load_scene
    from fissure.render.fragfile import read_fragments

    out = golden_run("tube")  # its golden preset's run, shared with tests/test_golden.py
    summary = json.loads((out / "summary.json").read_text())
    assert summary["per_frame"][0]["fragments"] == 1  # whole at rest
    frames = sorted((out / "fragments").glob("*.ply"))
    last = read_fragments(frames[-1])
    held, held_share = _main_fragment_of_rest_region(last, *HOLD)
    twisted, twisted_share = _main_fragment_of_rest_region(last, *TWIST)
    assert held_share > 0.8 and twisted_share > 0.8  # each end is (mostly) one piece
    assert held != twisted  # torn through: nothing joins the two ends any more
    sizes = summary["per_frame"][-1]["largest_fragments"]
    assert sizes[0] + sizes[1] > 0.8 * summary["n_tets"]  # two big pieces hold most of the tube
    axial, radial, tangential = _crack_normal_in_tube_frame(last, held)
    assert 25 < np.degrees(np.arccos(axial)) < 65  # a helix: neither a ring (0) nor a slit along the tube (90)
    assert tangential > 0 and abs(radial) < 0.5  # its sense follows the twist's; a surface through the wall
    # the held end stayed put; the twisted end went with its grip: x = p + u t + R(w t) (X - p)
    # (a surface point within a cell of the hold's edge may lie in a tet with a free corner)
    deep = np.array(HOLD[1]) - [0.042, 0.0, 0.0]
    in_hold = np.all((last.rest >= HOLD[0]) & (last.rest <= deep), axis=1)
    assert np.abs(last.positions[in_hold] - last.rest[in_hold]).max() < 1e-6
    spec = load_scene("tube").with_overrides(preset="golden")
    grip = next(c for c in spec.constraints if c.type == "kinematic")
    angle = grip.angular_velocity[0] * last.time
    R = np.array([[1, 0, 0], [0, np.cos(angle), -np.sin(angle)], [0, np.sin(angle), np.cos(angle)]])
    in_grip = np.all((last.rest >= grip.region_min) & (last.rest <= grip.region_max), axis=1)
    pivot = np.asarray(grip.pivot)
    target = pivot + last.time * np.asarray(grip.velocity) + (last.rest[in_grip] - pivot) @ R.T
    assert np.abs(last.positions[in_grip] - target).max() < 1e-4
    assert angle > 0.3  # it did turn, by more than the wall's shear strain at its strength needs
