"""The authoring preview (`fissure preview`): a scene's objects at rest, coloured by the strength of
their edges (every impurity layer and the random graph applied, as a run would), optionally cut by
a section plane, with the fibre directions as short strokes, a legend, and a one-line histogram.

A face's colour is the normal traction it can take: the lowest strength of its three edges (the
edge that would break first) times the face's relative strength for its direction to the fibres
(sim.model.strength; 1 without fibres), on
the viridis scale from 0 to the 99th percentile of the edge strengths (at least the largest material
strength, so an impurity never stretches the scale); the section plane shows
the tets on its low side (coordinate below the value), so the cut face looks into the body."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fissure.app.errors import UserError
from fissure.render.fragfile import FragmentFrame

STROKES_MAX = 600  # fibre strokes drawn at most (on as many surface faces, evenly picked)
HISTOGRAM_BINS = 20
RAMP = " .:-=+*#%@"


@dataclass(frozen=True)
class Cut:
    axis: int  # 0, 1, 2
    value: float

    @classmethod
    def parse(cls, text: str) -> "Cut":
        """`x=0.1`, `y=-0.05`, `z=0`: keep what lies below the plane."""
        name, sep, number = text.partition("=")
        name = name.strip().lower()
        if not sep or name not in ("x", "y", "z"):
            raise UserError(f"--cut {text}: expected AXIS=VALUE with AXIS x, y or z, e.g. --cut x=0.1")
        try:
            value = float(number)
        except ValueError:
            raise UserError(f"--cut {text}: {number.strip()!r} is not a number") from None
        if not np.isfinite(value):
            raise UserError(f"--cut {text}: the value must be finite")
        return cls("xyz".index(name), value)


def _viridis() -> np.ndarray:
    import cv2

    lut = cv2.applyColorMap(np.arange(256, dtype=np.uint8).reshape(256, 1), cv2.COLORMAP_VIRIDIS)
    return lut.reshape(256, 3)[:, ::-1].copy()  # RGB, sRGB-encoded


def surface_of(T: np.ndarray, graph, keep: np.ndarray):
    """Outward faces of the kept tets that no other kept tet shares: (tet, local face, face id,
    whether it is a cut face: its neighbour exists but was left out)."""
    tets, local = np.nonzero(keep[:, None] & np.ones((1, 4), bool))
    fid = graph.tet_faces[tets, local]
    ft = graph.face_tets[fid]
    other = np.where(ft[:, 0] == tets, ft[:, 1], ft[:, 0])
    boundary = (other < 0) | ~keep[np.maximum(other, 0)]
    cut = boundary & (other >= 0)
    return tets[boundary], local[boundary], fid[boundary], cut[boundary]


def _strokes(centres, normals, fibres, length, width):
    """Thin quads (two triangles each) along the fibre's part in each face's plane, lifted off it."""
    t = fibres - np.einsum("ij,ij->i", fibres, normals)[:, None] * normals
    norm = np.linalg.norm(t, axis=1)
    ok = norm > 0.2
    t, c, n = t[ok] / norm[ok, None], centres[ok], normals[ok]
    side = np.cross(n, t) * width / 2
    a, b = c - t * length / 2 + 0.02 * length * n, c + t * length / 2 + 0.02 * length * n
    quads = np.stack([a - side, b - side, b + side, a + side], axis=1)
    return np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])


def _histogram(strength: np.ndarray, reference: float) -> str:
    lo, hi = float(strength.min()), float(strength.max())
    counts, _ = np.histogram(strength, bins=HISTOGRAM_BINS, range=(lo, hi if hi > lo else lo + 1.0))
    bars = "".join(RAMP[int(np.ceil(c / counts.max() * (len(RAMP) - 1)))] if c else " " for c in counts)
    weak = np.mean(strength < 0.5 * reference)
    return (f"edge strength {_pa(lo)} |{bars}| {_pa(hi)}; median {_pa(float(np.median(strength)))}, "
            f"{100 * weak:.1f}% of {len(strength)} edges below half the strongest material's strength")


def _pa(value: float) -> str:
    for unit, scale in (("GPa", 1e9), ("MPa", 1e6), ("kPa", 1e3)):
        if abs(value) >= scale:
            return f"{value / scale:.3g} {unit}"
    return f"{value:.3g} Pa"


def render_preview(spec, res, cut: Cut | None = None):
    """(uint8 image [H, W, 3] with its legend, the histogram line, a few counts) of a scene."""
    from fissure.app.build.inputs import build_inputs
    from fissure.app.run import render_settings as look
    from fissure.render.renderer import render_frame
    from fissure.sim.model.graph import OUTWARD_FACES, EdgeGraph
    from fissure.sim.model.strength import edge_strengths, face_strength_scale

    inputs = build_inputs(spec)
    mesh = inputs.mesh
    graph = EdgeGraph.from_tets(mesh.T, mesh.n_vertices)
    strength = edge_strengths(mesh, graph, inputs.materials, spec.seed, inputs.fracture.random_graph)
    strongest = max(m.strength for m in inputs.materials)
    reference = max(strongest, float(np.percentile(strength, 99)))
    centroids = mesh.centroids()
    keep = np.ones(mesh.n_tets, bool) if cut is None else centroids[:, cut.axis] < cut.value
    if not keep.any():
        raise UserError(f"--cut {'xyz'[cut.axis]}={cut.value:g}: no tet lies below the plane "
                        f"(the objects span {mesh.X[:, cut.axis].min():.4g} .. {mesh.X[:, cut.axis].max():.4g})")
    tets, local, fid, cut_face = surface_of(mesh.T, graph, keep)
    tri = mesh.X[mesh.T[tets[:, None], OUTWARD_FACES[local]]]  # [K, 3, 3] outward
    face_strength = strength[graph.face_edges[fid]].min(axis=1)
    scale = face_strength_scale(mesh, inputs.materials)
    if scale is not None:
        face_strength = face_strength * scale.reshape(-1, 4)[tets, local]
    lut = _viridis()
    index = np.clip(np.round(255 * face_strength / reference), 0, 255).astype(np.int64)
    albedo = (lut[index] / 255.0) ** 2.2  # the renderer works in linear light
    strokes = np.zeros((0, 3, 3))
    if mesh.tet_fibre is not None:
        pick = np.linspace(0, len(tets) - 1, min(STROKES_MAX, len(tets))).astype(np.int64)
        normal = np.cross(tri[pick, 1] - tri[pick, 0], tri[pick, 2] - tri[pick, 0])
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        edge = float(np.median(np.linalg.norm(tri[:, 1] - tri[:, 0], axis=1)))
        strokes = _strokes(tri[pick].mean(axis=1), normal, mesh.tet_fibre[tets[pick]], 0.9 * edge, 0.12 * edge)
    all_tri = np.concatenate([tri, strokes])
    points = all_tri.reshape(-1, 3)
    frame = FragmentFrame(positions=points, rest=points, fragment=np.zeros(len(points)),
                          faces=np.arange(len(points)).reshape(-1, 3),
                          face_crack=np.concatenate([cut_face, np.ones(len(strokes))]))
    albedo = np.concatenate([albedo, np.full((len(strokes), 3), 0.95)])
    camera, light, style, _ = look.render_settings(spec, mesh)
    image = render_frame(frame, camera, light, style, res, albedo=albedo)
    legend(image, lut, reference, fibres=len(strokes) > 0, cut=cut)
    counts = {"tets": mesh.n_tets, "edges": graph.n_edges, "faces": len(tri), "strokes": len(strokes) // 2}
    return image, _histogram(strength, strongest), counts


LEGEND_MIN = (160, 120)  # pixels


def legend(image: np.ndarray, lut: np.ndarray, reference: float, fibres: bool, cut: Cut | None) -> None:
    """A colour bar with its scale (and the stroke and cut notes) drawn onto the image in place;
    none on an image smaller than LEGEND_MIN (it would cover it)."""
    import cv2

    h, w = image.shape[:2]
    if w < LEGEND_MIN[0] or h < LEGEND_MIN[1]:
        return
    bar_h, bar_w = max(int(0.5 * h), 40), max(w // 60, 8)
    x0, y0 = w - bar_w - max(w // 8, 60), (h - bar_h) // 2
    ramp = lut[np.linspace(255, 0, bar_h).astype(np.int64)]
    image[y0:y0 + bar_h, x0:x0 + bar_w] = ramp[:, None, :]
    cv2.rectangle(image, (x0 - 1, y0 - 1), (x0 + bar_w, y0 + bar_h), (30, 30, 30), 1)
    scale, thick = max(h / 1000, 0.35), 1
    for frac in (0.0, 0.5, 1.0):
        y = int(y0 + (1 - frac) * (bar_h - 1))
        cv2.putText(image, _pa(frac * reference), (x0 + bar_w + 4, y + 4), cv2.FONT_HERSHEY_SIMPLEX, scale,
                    (20, 20, 20), thick, cv2.LINE_AA)
    notes = ["face strength (weakest edge)"] + (["white strokes: fibres"] if fibres else [])
    if cut is not None:
        notes.append(f"cut at {'xyz'[cut.axis]} = {cut.value:g}")
    for i, note in enumerate(notes):
        cv2.putText(image, note, (8, int(18 + i * 22 * max(h / 480, 0.7))), cv2.FONT_HERSHEY_SIMPLEX, scale + 0.1,
                    (20, 20, 20), thick, cv2.LINE_AA)
