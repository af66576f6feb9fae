"""Keeping what libraries print about a bad input off the terminal, where fissure says it in one line
of its own: C libraries (libpng, libjpeg, OpenCV's logger) write to file descriptor 2 directly,
past Python's sys.stderr, so the descriptor itself is pointed at a temporary file meanwhile."""
from __future__ import annotations

import contextlib
import os
import sys
import tempfile


@contextlib.contextmanager
def native_stderr_captured():
    """Within it, what anything writes to file descriptor 2 goes to a temporary file (dropped)."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):  # no descriptor 2 (an embedding host): nothing to keep off
        yield
        return
    try:
        with tempfile.TemporaryFile() as sink:
            os.dup2(sink.fileno(), 2)
            try:
                yield
            finally:
                os.dup2(saved, 2)
    finally:
        os.close(saved)
