"""How far the drawn rest surface lies from each object's true shape: the tets' own faces against
the embedded render surface (sim.meshing.embedded). Prints one JSON object.

    python tests/benchmarks/bench_surface.py [NAME ...] [--presets quick full] [--subdivisions N]

For every object with an SDF shape (every built-in scene's; a surface file or a tet mesh file is
left out), the surface at rest is sampled at the centre and the edge midpoints of every drawn
triangle (where a flat triangle strays farthest from a curved shape; its corners lie on it) and
the shape's signed distance measured there, exactly for the analytic shapes. Reported per scene
and preset: tets, the cell, max and mean |distance| in mm and as a share of the cell, for `tets`
and for `embedded`, the triangles drawn and the seconds it took to place the embedded surface."""
import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))


def samples(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Each triangle's centre and its three edge midpoints."""
    p = points[faces]
    mids = 0.5 * (p + np.roll(p, 1, axis=1))
    return np.concatenate([p.mean(axis=1), mids.reshape(-1, 3)])


def measure(name: str, preset: str, subdivisions: int) -> dict:
    from fissure.app.build.inputs import build_mesh
    from fissure.app.build.render_surface import embedded_surface
    from fissure.app.build.shapes import solid
    from fissure.app.scene.load import load_scene
    from fissure.sim.fracture import topology
    from fissure.sim.model.graph import EdgeGraph

    spec = load_scene(name).with_overrides(preset=preset)
    mesh, _ = build_mesh(spec)
    graph = EdgeGraph.from_tets(mesh.T, mesh.n_vertices)
    none = np.zeros(len(graph.faces), bool)
    surf = topology.surface(graph, mesh.T, none)
    started = time.perf_counter()
    emb = embedded_surface(_with_subdivisions(spec, subdivisions), mesh)
    frame = emb.frame(mesh.X, mesh.T, mesh.T, surf.triangles, surf.tet, surf.crack, np.zeros(len(surf.tet), np.int32),
                      mesh.tet_material[surf.tet])
    seconds = time.perf_counter() - started
    row = {"scene": name, "preset": preset, "tets": int(mesh.n_tets), "objects": []}
    tri_object = np.searchsorted(mesh.object_nodes, surf.triangles[:, 0], side="right") - 1
    emb_object = tri_object[frame.face_source]
    for i, obj in enumerate(spec.objects):
        if obj.mesh is not None or obj.surface is not None:
            continue
        shape, local = _shape(obj, solid, f"objects[{i}]")
        cell = float(obj.cell_size)
        entry = {"object": obj.name, "shape": obj.shape, "cell_mm": round(1e3 * cell, 3),
                 "subdivisions": int(emb.subdivisions[i])}
        for what, pts, faces in (("tets", mesh.X, surf.triangles[tri_object == i]),
                                 ("embedded", frame.rest, frame.faces[emb_object == i])):
            d = np.abs(shape.sdf(local(samples(pts, faces))))
            entry[what] = {"triangles": int(len(faces)), "max_mm": round(1e3 * float(d.max()), 4),
                           "mean_mm": round(1e3 * float(d.mean()), 4), "max_cells": round(float(d.max()) / cell, 4),
                           "mean_cells": round(float(d.mean()) / cell, 5)}
        row["objects"].append(entry)
    row["embedded_s"] = round(seconds, 3)
    return row


def _with_subdivisions(spec, n):
    import dataclasses

    return dataclasses.replace(spec, render=dataclasses.replace(spec.render, surface="embedded", subdivisions=n))


def _shape(obj, solid, what):
    """The object's SDF shape and world -> its frame."""
    from fissure.sim.meshing import sdf

    if obj.shape == "box":
        shape, frame = sdf.Box(tuple(obj.size)), np.eye(3)
    else:
        implicit, frame, _ = solid(obj, what)
        shape = implicit.shape
    center = np.asarray(obj.center, dtype=np.float64)
    return shape, lambda p: (p - center) @ np.asarray(frame).T


def main(argv=None) -> int:
    from fissure.app.scene.load import builtin_scenes

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*")
    parser.add_argument("--presets", nargs="+", default=["quick", "full"])
    parser.add_argument("--subdivisions", type=int, default=3)
    args = parser.parse_args(argv)
    rows = [measure(name, preset, args.subdivisions) for name in (args.names or [s[0] for s in builtin_scenes()])
            for preset in args.presets]
    print(json.dumps({"subdivisions": args.subdivisions, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
