"""The bend angle of a bar, and the angle at its first crack (the scene's `[measure]` table).

A bar lies along `axis` in rest space. Its two **end segments** are the nodes whose rest
coordinate along the axis lies within `end_length` of the bar's rest ends (the extremes of all
rest positions along the axis). Each segment's rotation is the best-fitting rotation (Kabsch: the
least-squares rigid motion) that takes its nodes' rest positions to their current ones, so
translating or turning the whole bar changes nothing, and the segment's own elastic or plastic
strain hardly does. The **bend angle** is the angle between the two segments' current axes
(`R_left a` and `R_right a`), in degrees: 0 for a straight bar, 90 for an L, 180 for a bar folded
flat onto itself. Nodes made by node splitting keep their rest position, so a torn bar still has
both segments.

The **first crack** is the first time step after which some face of the mesh has separated (its
three edges broken, or a tet failed): the first opening in the material, not merely the first
broken edge. `BendTracker` watches a World for it after every step and records the bend angle
then. Computed here from what the World exposes (`frame_state()`, `face_separated`); sim knows
nothing of it."""
from __future__ import annotations

import numpy as np

AXES = {"x": 0, "y": 1, "z": 2}


def _rotation(rest: np.ndarray, current: np.ndarray) -> np.ndarray:
    """The proper rotation R minimising sum |R (X - mean X) - (x - mean x)|^2 (Kabsch)."""
    p = rest - rest.mean(axis=0)
    q = current - current.mean(axis=0)
    u, _, vt = np.linalg.svd(q.T @ p)
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    return u @ np.diag([1.0, 1.0, d]) @ vt


def end_segments(rest: np.ndarray, axis: str, end_length: float) -> tuple[np.ndarray, np.ndarray]:
    """Boolean masks of the nodes in the low and the high end segment."""
    s = rest[:, AXES[axis]]
    lo, hi = s.min(), s.max()
    return s <= lo + end_length, s >= hi - end_length


def bend_angle(rest: np.ndarray, positions: np.ndarray, axis: str = "x", end_length: float = 0.05) -> float:
    """Degrees between the two end segments' current axes (see the module docstring)."""
    rest = np.asarray(rest, dtype=np.float64)
    positions = np.asarray(positions, dtype=np.float64)
    low, high = end_segments(rest, axis, end_length)
    if low.sum() < 3 or high.sum() < 3 or (low & high).any():
        raise ValueError(f"measure.end_length = {end_length}: each end segment needs 3 nodes or more and "
                         f"they must not overlap")
    a = np.zeros(3)
    a[AXES[axis]] = 1.0
    ends = [_rotation(rest[m], positions[m]) @ a for m in (low, high)]
    return float(np.degrees(np.arccos(np.clip(ends[0] @ ends[1], -1.0, 1.0))))


class BendTracker:
    """Per-frame bend angles and the angle at the first crack of a World's bar."""

    def __init__(self, axis: str, end_length: float):
        self.axis = axis
        self.end_length = end_length
        self.first_crack: dict | None = None  # {"step", "time", "angle"} once a face has separated

    def angle(self, state) -> float:
        return bend_angle(state.rest, state.positions, self.axis, self.end_length)

    def after_step(self, world) -> None:
        """Call after every world.step(): records the first crack's step, time and bend angle."""
        if self.first_crack is None and world.face_separated.any():
            self.first_crack = {"step": world.step_index, "time": round(world.time, 9),
                                "angle": round(self.angle(world.frame_state()), 4)}

    def restore(self, summary: dict) -> None:
        """Continue from a resumed run's summary (what summary() wrote into it)."""
        if summary.get("first_crack_step") is not None:
            self.first_crack = {"step": summary["first_crack_step"], "time": summary["first_crack_time"],
                                "angle": summary["bend_angle_at_first_crack"]}

    def summary(self) -> dict:
        crack = self.first_crack or {}
        return {"bend_axis": self.axis, "bend_end_length": self.end_length,
                "bend_angle_at_first_crack": crack.get("angle"), "first_crack_step": crack.get("step"),
                "first_crack_time": crack.get("time")}
