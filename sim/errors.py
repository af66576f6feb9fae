"""Errors raised by sim on bad data; app turns them into one-line user errors."""


class SimInputError(ValueError):
    """Input arrays or files that cannot be simulated (degenerate mesh, bad indices, NaN)."""


class MeshError(SimInputError):
    """A tet mesh that fails validation; the message names the file (or source) and the problem."""


class BlowUp(RuntimeError):
    """Numerical blow-up (NaN, exploding energy); the message says where and when."""
