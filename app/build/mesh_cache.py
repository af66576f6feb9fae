"""Meshed shapes cached on disk: `$FISSURE_CACHE_DIR/meshes/<key>.npz`, else
`~/.cache/fissure/meshes/`. The key is a sha256 of what decides the mesh (the shape and its
dimensions or the surface file's bytes, cell size, jitter, seed) and of the mesher's source, so
a changed mesher never reads an old mesh. Written atomically; an unreadable entry is remade."""
from __future__ import annotations

import hashlib
import json
import os
import zipfile
from pathlib import Path

import numpy as np

from fissure.app.paths import source_digest
from fissure.render.atomic import atomic_path

# the code that decides a mesh (files, or folders of them): a change in any of these makes new keys
MESHER_SOURCES = ("sim/meshing", "app/build/shapes.py", "app/build/outline_image.py", "app/build/images.py",
                  "app/build/surface_file.py")
_SOURCE_DIGEST: str | None = None


def cache_dir() -> Path:
    root = os.environ.get("FISSURE_CACHE_DIR")
    return (Path(root) if root else Path.home() / ".cache" / "fissure") / "meshes"


def _source_digest() -> str:
    global _SOURCE_DIGEST
    if _SOURCE_DIGEST is None:
        _SOURCE_DIGEST = source_digest(MESHER_SOURCES)
    return _SOURCE_DIGEST


def file_digest(path: Path) -> str:
    """sha256 of a file's bytes (a surface's mesh depends on what it holds, not its name)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def mesh_key(record: dict) -> str:
    """sha256 of a JSON record (sorted keys) and the mesher's source."""
    text = json.dumps({"mesh": record, "code": _source_digest()}, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def load(key: str) -> tuple[np.ndarray, np.ndarray] | None:
    path = cache_dir() / f"{key}.npz"
    try:  # a truncated or garbled entry (a killed writer, a full disk) is a miss: the mesh is made again
        with np.load(path) as data:
            X, T = data["X"], data["T"]
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile):
        return None
    if X.ndim != 2 or X.shape[1:] != (3,) or T.ndim != 2 or T.shape[1:] != (4,) or X.dtype != np.float64:
        return None
    if not np.issubdtype(T.dtype, np.integer) or (T.size and (T.min() < 0 or T.max() >= len(X))):
        return None
    return X, T


def store(key: str, X: np.ndarray, T: np.ndarray) -> None:
    """Write the entry; a cache folder that cannot be written is no error (the mesh is made again
    next time)."""
    try:
        with atomic_path(cache_dir() / f"{key}.npz") as tmp:
            np.savez(tmp, X=X, T=T)
    except OSError:
        pass


def cached(record: dict, make) -> tuple[np.ndarray, np.ndarray]:
    """The mesh for `record`: from the cache, else `make()` (and stored)."""
    key = mesh_key(record)
    hit = load(key)
    if hit is not None:
        return hit
    X, T = make()
    store(key, X, T)
    return X, T
