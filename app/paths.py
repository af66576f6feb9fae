"""Where the repository's own files live. The package is installed editable (see the Makefile),
so the assets are found next to the `app` package rather than through package data."""
from __future__ import annotations

import errno
import hashlib
import os
from pathlib import Path

_ABSENT = (errno.ENOENT, errno.ENOTDIR, errno.ELOOP)  # nothing there: a usable name all the same


def repo_root() -> Path:
    return Path(__file__).resolve().parents[1]


def assets_dir() -> Path:
    return repo_root() / "assets"


def scenes_dir() -> Path:
    """The built-in scenes: every `*.toml` here is selectable by its stem (`fissure run slab`)."""
    return assets_dir() / "scenes"


def source_digest(sources) -> str:
    """sha256 of the repository's Python files under `sources` (files, or folders searched to any
    depth), their paths included: a key that changes whenever that code does."""
    root = repo_root()
    h = hashlib.sha256()
    for source in sources:
        path = root / source
        for f in sorted(path.rglob("*.py")) if path.is_dir() else [path]:
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def unusable_name(path: Path) -> str | None:
    """Why the file system cannot take the name `path` (too long, a NUL in it), or None if it can
    (whether or not something is there)."""
    try:
        os.stat(path)
    except ValueError as err:
        return str(err)
    except OSError as err:
        return None if err.errno in _ABSENT else (err.strerror or str(err))
    return None
