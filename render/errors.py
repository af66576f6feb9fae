"""Errors for files render reads. render does not import app; app turns these into UserErrors."""
from __future__ import annotations

from pathlib import Path


class RenderFileError(Exception):
    """A file that is missing or not what it should be. One line: the file and the problem."""

    def __init__(self, path, problem: str):
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}")


class FrameFileError(RenderFileError):
    """A fragment file (PLY) that is missing, truncated or not in fissure's frame format."""


class ImageFileError(RenderFileError):
    """A PNG that cannot be read, or an image array that cannot be written as one."""
