"""The soft scenes (assets/scenes/steak.toml, loaf.toml, pizza.toml) show what they
are meant to, measured from what a run leaves: the steak tears along its grain and through its
painted fat, the loaf comes apart in two halves with its meat core torn too, the pizza's cheese
flows plastically before anything tears and keeps a permanent set, its dough does not flow. Each
runs its small `golden` preset (a few frames), so each takes seconds."""
import json

import numpy as np
import pytest
from helpers import ROOT, run_fissure, scene_world

SCENES = ROOT / "assets" / "scenes"


def _golden_run(golden_run, scene):
    """The scene's golden run (its `golden` preset, 3 frames), shared with tests/test_golden.py."""
    out = golden_run(scene)
    return out, json.loads((out / "summary.json").read_text())


def _crack_faces(frame):
    """Rest centroids, rest unit normals and rest areas of the crack faces of a FragmentFrame."""
    R = frame.rest[frame.faces].astype(np.float64)
    n = np.cross(R[:, 1] - R[:, 0], R[:, 2] - R[:, 0])
    area = 0.5 * np.linalg.norm(n, axis=1)
    crack = frame.face_crack.astype(bool) & (area > 0)
    return R[crack].mean(axis=1), n[crack] / (2 * area[crack, None]), area[crack], crack


@pytest.mark.xdist_group("golden_steak")
def test_the_steak_tears_along_its_grain_and_through_its_fat(golden_run):
    import cv2

    from fissure.render.fragfile import read_fragments

    out, summary = _golden_run(golden_run, "steak")
    big = summary["per_frame"][-1]["largest_fragments"]
    assert len(big) >= 2 and big[1] > 0.2 * summary["n_tets"]  # torn in two
    frame = read_fragments(out / "fragments" / "0002.ply")
    centre, _, area, crack = _crack_faces(frame)
    # the tear's direction in the top view: the principal axis of the largest piece's crack faces
    # (area-weighted, rest space; crumbs and side cracks left out), against the fibres (45 deg
    # between +x and +z); a square-across tear (along z, what a pull along x makes of an isotropic
    # steak) would be 45 deg off
    face_frag = frame.fragment[frame.faces[:, 0]][crack]
    ids, counts = np.unique(frame.fragment, return_counts=True)
    main = face_frag == ids[np.argmax(counts)]
    xz, a = centre[main][:, [0, 2]], area[main]
    d = xz - (a[:, None] * xz).sum(axis=0) / a.sum()
    _, vecs = np.linalg.eigh((a[:, None, None] * d[:, :, None] * d[:, None, :]).sum(axis=0))
    line = vecs[:, -1]
    fibre = np.array([1.0, 1.0]) / np.sqrt(2.0)
    to_fibre = np.degrees(np.arccos(min(1.0, abs(line @ fibre))))
    assert to_fibre < 15.0, f"the tear runs {to_fibre:.0f} deg off the grain"
    # the fat (assets/steak/fat.png, projected over the steak's rest bounds as the scene's layer
    # is): far more of the crack lies in it than the steak's share of fat
    fat = cv2.imread(str(ROOT / "assets" / "steak" / "fat.png"), cv2.IMREAD_GRAYSCALE) / 255.0
    steak = cv2.imread(str(ROOT / "assets" / "steak" / "outline.png"), cv2.IMREAD_GRAYSCALE) < 128
    lo, hi = frame.rest.min(axis=0), frame.rest.max(axis=0)
    h, w = fat.shape
    u = np.clip(((centre[:, 0] - lo[0]) / (hi[0] - lo[0]) * w).astype(int), 0, w - 1)
    v = np.clip(((centre[:, 2] - lo[2]) / (hi[2] - lo[2]) * h).astype(int), 0, h - 1)
    in_fat = area[fat[v, u] > 0.5].sum() / area.sum()
    share = fat[steak].mean()
    assert in_fat > 2.0 * share, (in_fat, share)


@pytest.mark.xdist_group("golden_loaf")
def test_the_loaf_comes_apart_in_two_halves_and_its_meat_core_tears_too(golden_run):
    from fissure.render.fragfile import read_fragments

    out, summary = _golden_run(golden_run, "loaf")
    assert summary["separated_time"] is not None
    frame = read_fragments(out / "fragments" / "0002.ply")
    tets = summary["n_tets"]
    big = summary["per_frame"][-1]["largest_fragments"]
    assert big[0] < 0.75 * tets and big[1] > 0.25 * tets  # no piece holds the loaf together
    # the two biggest pieces: one on each side (rest x), each with meat on its crack faces
    _, _, area, crack = _crack_faces(frame)
    face_frag = frame.fragment[frame.faces[:, 0]]
    rest_x = frame.rest[frame.faces].mean(axis=1)[:, 0]
    P = frame.positions[frame.faces].astype(np.float64)  # each piece is closed: its volume by the divergence theorem
    volume = np.bincount(face_frag, weights=np.einsum("ij,ij->i", P[:, 0], np.cross(P[:, 1], P[:, 2])) / 6.0)
    pieces = np.argsort(volume)[::-1][:2]  # (not the pieces with the most faces: a jagged middle chunk has many)
    sides = [np.median(rest_x[face_frag == p]) for p in pieces]
    assert min(sides) < -0.02 and max(sides) > 0.02, sides
    meat = 1  # the second material of loaf.toml
    for p in pieces:
        on_p = crack & (face_frag == p)
        assert np.any(frame.face_material[on_p] == meat), f"piece {p} shows no torn meat"
    # and they have moved apart: the gap between them along x grew with the hands
    cur_x = frame.positions[frame.faces].mean(axis=1)[:, 0]
    moved = [np.median(cur_x[face_frag == p]) - np.median(rest_x[face_frag == p]) for p in pieces]
    assert max(moved) - min(moved) > 0.01, moved


def test_the_pizzas_cheese_flows_before_anything_tears_and_its_dough_does_not(tmp_path):
    """In process, step by step: in the first step most of the cheese flows while hardly an edge
    breaks (the plastic return comes before the fracture pass of a step, sim.world), the tear comes
    in the steps after; afterwards the cheese keeps a permanent set (F_p away from I) and the
    elastic dough has none."""
    spec, inputs, w = scene_world("pizza", "golden")
    try:
        m = w.body.n_tets
        cheese = inputs.mesh.tet_material[:m] == list(spec.materials).index("cheese")
        history = []
        for _ in range(spec.substeps_per_frame):
            w.step()
            history.append((w.plastic.plastic_tets(m), w.broken_edges))
        (flowed, broken), final = history[0], history[-1][1]
        assert flowed > 0.5 * cheese.sum() and broken < 0.1 * final, history
        Fp = w.plastic.plastic_deformation(m)
        set_ = np.linalg.norm(Fp - np.eye(3), axis=(1, 2))
        solid = ~w.fracture.failed_mask()[:m]  # failed tets (chips) leave the solve as rigid bodies
        dough, cheese = solid & ~cheese, solid & cheese
        assert set_[dough].max() < 1e-9  # round-off: the dough never flowed
        assert np.mean(set_[cheese] > 1e-3) > 0.2 and set_[cheese].max() > 0.02, np.percentile(set_[cheese], [50, 90, 100])
        assert np.abs(np.linalg.det(Fp[solid]) - 1.0).max() < 1e-5
    finally:
        w.close()


@pytest.mark.parametrize("scene", ["steak", "loaf", "pizza"])
def test_full_presets_follow_table_2(scene):
    """The full preset's time step, density, E and nu are Table 2's (Mandal et al. 2022 supplement);
    its tet count is checked by `fissure check` (README/docs), too slow to mesh here."""
    from fissure.app.scene.load import load_scene

    table2 = {"steak": {"steak": (1e9, 0.4)}, "pizza": {"dough": (1e7, 0.4), "cheese": (1e7, 0.4)},
              "loaf": {"bread": (1e7, 0.35), "meat": (1e9, 0.4)}}
    spec = load_scene(scene).with_overrides(preset="full")
    assert spec.dt == 5e-3
    for name, (E, nu) in table2[scene].items():
        m = spec.materials[name]
        assert (m.E, m.nu, m.density) == (E, nu, 1e3)


def test_a_preset_may_set_the_shadow_map_and_is_checked_like_the_render_key(tmp_path):
    from fissure.app.errors import UserError
    from fissure.app.scene.load import load_scene

    spec = load_scene("steak")
    assert spec.with_overrides(preset="golden").render.shadow_map == 256
    assert spec.with_overrides(preset="quick").render.shadow_map == spec.render.shadow_map == 1024
    bad = tmp_path / "bad.toml"
    bad.write_text((SCENES / "pizza.toml").read_text().replace("shadow_map = 256", "shadow_map = 32"))
    with pytest.raises(UserError, match=r"presets\.golden\.shadow_map = 32: must be in 64\.\.8192"):
        load_scene(str(bad))
