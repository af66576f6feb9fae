"""A fracturing tet world: the body, its terms, the implicit solve, fracture and topology, stepped
together (world); the device buffers it leases (pool); its state for checkpoints (checkpoint)."""
from fissure.sim.world.world import Constraint, FractureSettings, FrameState, TetState, World

__all__ = ["Constraint", "FractureSettings", "FrameState", "TetState", "World"]
