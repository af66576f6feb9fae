"""A World's state between steps as one flat dict of numpy arrays, and back: what a resumed run
needs to go on bit for bit as if it had never stopped (`fissure run --resume`).

Each part of a World says which of its fields are state (`snapshot()` / `restore()`); everything
else is either set from the scene when the World is built (materials, strengths, the edge graph:
drawn again from the same seed) or recomputed at every step (Hessians, PCG vectors, x_prev).
Scalars are stored as 0-d arrays, so one .npz holds it all."""
from __future__ import annotations

import numpy as np

FORMAT = 1  # bump when the meaning of a stored array changes


def world_state(world) -> dict:
    """Everything of `world` that the next step reads or writes, as numpy arrays."""
    state = {"format": FORMAT, **world.snapshot()}
    return {key: np.asarray(value) for key, value in state.items()}


def restore_world(world, state: dict) -> None:
    """Put a World built from the same scene into a stored state (world_state's inverse)."""
    if int(state["format"]) != FORMAT:
        raise ValueError(f"checkpoint format {int(state['format'])}, expected {FORMAT}")
    world.restore(state)
