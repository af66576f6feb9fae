"""Closed surface files (OBJ, PLY, STL, GLB) read with trimesh into arrays for sim.meshing.surface.
Every problem is one UserError line naming the file: unreadable, empty, open, not manifold,
self-intersecting (sim.meshing.surface.closed_surface_problem)."""
from __future__ import annotations

import functools
import logging
import warnings
from pathlib import Path

import numpy as np

from fissure.app.errors import UserError


def read_surface(path: Path, what: str, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(vertices [n, 3] scaled, triangles [m, 3]) of a closed surface file, checked. Read once
    per process and file version (`fissure run` estimates the tets, then meshes)."""
    stat = Path(path).stat()
    V, F = _checked_surface(Path(path), stat.st_mtime_ns, stat.st_size, float(scale), what)
    return V.copy(), F.copy()


@functools.lru_cache(maxsize=8)
def _checked_surface(path: Path, mtime_ns: int, size: int, scale: float, what: str):
    from fissure.sim.meshing.surface import closed_surface_problem

    V, F = _load(path, what)
    V = V * scale
    problem = closed_surface_problem(V, F)
    if problem:
        raise UserError(f"{what}: {path.name} {problem}")
    return V, F


def _trimesh_load(path: Path, process: bool):
    import trimesh

    logging.getLogger("trimesh").setLevel(logging.ERROR)  # it logs what it could not parse; we say it once
    with warnings.catch_warnings():  # (numpy's and trimesh's own about odd values: the error says it)
        warnings.simplefilter("ignore")
        return trimesh.load(str(path), force="mesh", process=process, validate=False)


def _first_not_finite(path: Path) -> str:
    """'' or the problem of the file's first vertex that is not finite, found in its vertices as
    read, before trimesh's processing drops such vertices (which left "an open surface"). The
    processing load itself is left as it was: it merges each mesh of a GLB on its own."""
    V = np.asarray(getattr(_trimesh_load(path, process=False), "vertices", np.zeros((0, 3))), dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(V.reshape(-1, 3)).all(axis=1))
    return f"vertex {int(bad[0])} is not finite ({V.reshape(-1, 3)[bad[0]].tolist()})" if len(bad) else ""


def _load(path: Path, what: str) -> tuple[np.ndarray, np.ndarray]:
    try:
        problem = _first_not_finite(path)
        # process: merge coincident vertices (STL stores every triangle's own); not validate,
        # which would also drop what we want to report (and needs scipy)
        mesh = None if problem else _trimesh_load(path, process=True)
    except Exception as err:  # trimesh raises many types for unreadable files; all mean that
        reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        if isinstance(err, ImportError) and err.name in ("charset_normalizer", "chardet"):
            reason = "its bytes are not UTF-8 text"  # (trimesh looks for a module to guess the encoding)
        raise UserError(f"{what}: cannot read {path.name} as a surface ({reason})") from None
    if problem:
        raise UserError(f"{what}: {path.name}: {problem}")
    V = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=np.float64).reshape(-1, 3)
    F = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=np.int64).reshape(-1, 3)
    degenerate = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    return V, F[~degenerate]
