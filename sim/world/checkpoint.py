"""A World's state between steps as one flat dict of numpy arrays, and back: what a resumed run
needs to go on bit for bit as if it had never stopped (`fissure run --resume`).

Each device object says which of its fields are state (`state()` / `load_state()`); everything
else is either set from the scene when the World is built (materials, strengths, the edge graph:
drawn again from the same seed) or recomputed at every step (Hessians, PCG vectors, x_prev).
Scalars are stored as 0-d arrays, so one .npz holds it all."""
from __future__ import annotations

import numpy as np

from sim.state import nested, subset

FORMAT = 1  # bump when the meaning of a stored array changes


def world_state(world) -> dict:
    """Everything of `world` that the next step reads or writes, as numpy arrays."""
    state = {"format": FORMAT, "time": world.time, "step_index": world.step_index,
             "broken_edges": world.broken_edges, "splits": world.splits,
             "separated_at": np.asarray(world.separated_at if world.separated_at else (), dtype=np.float64),
             "is_chip": world.is_chip, "face_separated": world.face_separated, "face_kept": world.face_kept}
    for prefix, part in _parts(world):
        state.update(nested(prefix, part.snapshot()))
    return {key: np.asarray(value) for key, value in state.items()}


def restore_world(world, state: dict) -> None:
    """Put a World built from the same scene into a stored state (world_state's inverse)."""
    if int(state["format"]) != FORMAT:
        raise ValueError(f"checkpoint format {int(state['format'])}, expected {FORMAT}")
    for prefix, part in _parts(world):
        part.restore(subset(state, prefix))
    world.time = float(state["time"])
    world.step_index = int(state["step_index"])
    world.broken_edges = int(state["broken_edges"])
    world.splits = int(state["splits"])
    sep = state["separated_at"]
    world.separated_at = (int(sep[0]), float(sep[1])) if sep.size else None
    world.is_chip = np.array(state["is_chip"], dtype=bool)
    world.face_separated = np.array(state["face_separated"], dtype=bool)
    world.face_kept = np.array(state["face_kept"], dtype=bool)
    world._update_piece_surface()


def _parts(world):
    # the body first: the others' counts (nodes, tets) are the body's
    return (("body", world.body), ("fracture", world.fracture), ("chips", world.chips),
            ("plastic", world.plastic), ("solver", world.solver))
