"""The porcelain column (assets/scenes/column.toml): struck by the hammer ball, it
shatters brittly. Run as `fissure run` runs it (the golden preset, three frames) and measured
from its outputs (summary.json, the fragment files)."""
import json

import numpy as np
import pytest


def _rigid_misfit(rest, now):
    """How far a piece is from a rigid motion of its rest shape: the largest distance of a vertex
    from the best-fitting rotation and translation of the rest positions (Kabsch), over the
    piece's size (the largest distance of a rest vertex from the rest centroid)."""
    rest = np.asarray(rest, np.float64)
    now = np.asarray(now, np.float64)
    a, b = rest - rest.mean(axis=0), now - now.mean(axis=0)
    u, _, vt = np.linalg.svd(a.T @ b)
    d = np.sign(np.linalg.det(u @ vt))
    rot = u @ np.diag([1.0, 1.0, d]) @ vt  # a @ rot ~ b
    return float(np.linalg.norm(a @ rot - b, axis=1).max() / np.linalg.norm(a, axis=1).max())


@pytest.mark.xdist_group("golden_column")
def test_the_struck_porcelain_column_shatters_brittly(golden_run):
    """Intact at rest; the hammer ball reaches it at t = 0.0125 s, and by the next frame (t = 0.04 s)
    it has shattered (in this coarse preset, from its foot up, where the blow bends it most):
    five or more pieces of different sizes, each at least 2 % of the column (not one clean
    crack), the largest under 80 %, the biggest four holding most of it (not dust); measured: 10
    pieces, the largest [693, 173, 46, 37, 34] of 1,096 tets. It breaks at
    small strain: nothing flows, and the pieces fly off hardly deformed: each piece's vertices
    lie within 2.5 % of its size of its rest shape moved rigidly, half of them within 1 %
    (measured 0.3-1.7 %: the 0.2 % breaking strain, strength / E, plus cracks that opened inside
    a piece without cutting it through)."""
    from fissure.render.fragfile import read_fragments

    out = golden_run("column")  # its golden preset's run, shared with tests/test_golden.py
    summary = json.loads((out / "summary.json").read_text())
    n = summary["n_tets"]
    frames = summary["per_frame"]
    assert frames[0]["fragments"] == 1 and frames[0]["broken_edges"] == 0  # whole before the strike
    struck = frames[1]
    sizes = np.array(struck["largest_fragments"])
    assert struck["fragments"] >= 6  # shattered: many pieces
    assert (sizes >= 0.02 * n).sum() >= 5, sizes  # at least five real pieces, not one crack
    assert sizes[0] < 0.8 * n, sizes  # the column is no longer one piece with chips off it
    assert sizes[1] > 3 * sizes[3], sizes  # pieces of varied sizes
    assert sizes[:4].sum() > 0.6 * n, sizes  # not dust: the big pieces hold most of the column
    assert all(f["plastic_tets"] == 0 for f in frames)
    last = read_fragments(out / "fragments" / "0002.ply")
    ids, counts = np.unique(last.fragment, return_counts=True)
    misfits = []
    for fid, count in zip(ids, counts):
        if count >= 16:  # a piece with enough vertices to tell its shape
            piece = last.fragment == fid
            misfits.append(_rigid_misfit(last.rest[piece], last.positions[piece]))
    assert len(misfits) >= 5, misfits
    assert max(misfits) < 0.025 and np.median(misfits) < 0.01, misfits
