"""Where the repository's own files live. The package is installed editable (see the Makefile),
so the assets are found next to the `app` package rather than through package data."""
from __future__ import annotations

from pathlib import Path


def repo_root() -> Path:
    return Path(__file__).resolve().parents[1]


def assets_dir() -> Path:
    return repo_root() / "assets"


def scenes_dir() -> Path:
    """The built-in scenes: every `*.toml` here is selectable by its stem (`fissure run slab`)."""
    return assets_dir() / "scenes"
