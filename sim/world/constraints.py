"""Boundary conditions of a World: fixed and kinematic regions (Constraint), which nodes they hold,
and which motion holds each tet (what a crumb may not tie together: sim.fracture.topology)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.model.body import FIXED, FREE, KINEMATIC


@dataclass(frozen=True)
class Constraint:
    """Nodes whose rest position lies in [region_min, region_max] are fixed, or move rigidly
    until time `until` (then released): a node with rest position X is at
    pivot + velocity t + R(angular_velocity t) (X - pivot), R the rotation by |angular_velocity| t
    about angular_velocity (right-handed)."""

    kind: str  # "fixed" | "kinematic"
    region_min: tuple
    region_max: tuple
    velocity: tuple = (0.0, 0.0, 0.0)
    until: float = float("inf")
    angular_velocity: tuple = (0.0, 0.0, 0.0)  # rad/s
    pivot: tuple | None = None  # a point of the axis at t = 0; None: the centre of the region

    def pivot_point(self) -> np.ndarray:
        if self.pivot is not None:
            return np.asarray(self.pivot, dtype=np.float64)
        return 0.5 * (np.asarray(self.region_min, dtype=np.float64) + np.asarray(self.region_max, dtype=np.float64))


def constrained_nodes(X: np.ndarray, constraints: list[Constraint]):
    """Per-node bc kind, prescribed velocity, release time, angular velocity and pivot (later
    constraints win): Body.set_bc's arguments."""
    n = len(X)
    kind = np.full(n, FREE, np.int32)
    vel, omega, pivot = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    until = np.full(n, np.inf)
    for c in constraints:
        inside = np.all((X >= np.asarray(c.region_min)) & (X <= np.asarray(c.region_max)), axis=1)
        moving = c.kind == "kinematic"
        kind[inside] = KINEMATIC if moving else FIXED
        vel[inside] = c.velocity if moving else 0.0
        until[inside] = c.until if moving else np.inf
        turning = moving and any(c.angular_velocity)
        omega[inside] = c.angular_velocity if turning else 0.0
        pivot[inside] = c.pivot_point() if turning else 0.0  # a translation has none
    return kind, vel, until, omega, pivot


def tet_anchor(T_cur: np.ndarray, nodes: dict) -> tuple[np.ndarray, np.ndarray]:
    """Per tet, which motion holds one of its nodes (-1: none): fixed nodes share one,
    kinematic ones one per prescribed motion (velocity, angular velocity, pivot: what matters
    is whether a crumb would tie together things that move differently); and whether it
    holds three or four of them (a face of the tet is in the constraint's grip)."""
    bc = nodes["bc"]
    held = np.isin(bc, (FIXED, KINEMATIC))
    motion = np.column_stack([bc, nodes["bc_velocity"], nodes["bc_angular_velocity"], nodes["bc_pivot"]])[held]
    _, node_anchor = np.unique(motion, axis=0, return_inverse=True)
    anchor = np.full(len(bc), -1, dtype=np.int64)
    anchor[held] = node_anchor.reshape(-1)
    return anchor[T_cur].max(axis=1), held[T_cur].sum(axis=1) >= 3
