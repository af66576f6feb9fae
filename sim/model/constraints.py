"""Boundary conditions: fixed and kinematic regions (Constraint, a [[constraints]] table), which
nodes they hold, and which motion holds each tet (what a crumb may not tie together:
sim.fracture.topology). Host, numpy: a scene can be checked without Taichi."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fissure.sim.keys import Choice, Keyframes, KeyProblem, Real, Text, Vector, format_value, key

# a node's boundary condition (sim.model.body.Body.bc); RIGID: a chip of debris (sim.fracture.chips)
FREE, FIXED, KINEMATIC, RIGID = 0, 1, 2, 3

TYPES = ("fixed", "kinematic")
_VEC3 = Vector(3, Real())


@dataclass(frozen=True)
class Constraint:
    """[[constraints]]: the nodes whose rest position lies in [region_min, region_max] are held
    fixed, or moved rigidly - at `velocity`, turning at `angular_velocity` about the axis through
    `pivot` - until time `until` (then released): a node with rest position X is at
    pivot + velocity t + R(angular_velocity t) (X - pivot), R the rotation by |angular_velocity| t
    about angular_velocity (right-handed)."""

    type: str = key(rule=Choice(TYPES), aliases=("kind",),
                    doc="fixed: held at rest; kinematic: moved rigidly at `velocity`, turning at `angular_velocity`")
    region_min: tuple = key(rule=_VEC3, aliases=("min", "box_min", "lower"), doc="lower corner of the region (m)")
    region_max: tuple = key(rule=_VEC3, aliases=("max", "box_max", "upper"), doc="upper corner of the region (m)",
                            range_text="> `region_min` in every component")
    velocity: tuple = key((0.0, 0.0, 0.0), _VEC3, ("speed", "v"),
                          doc="kinematic only (an error on a fixed constraint): prescribed velocity (m/s)")
    until: float = key(float("inf"), Real(gt=0, allow_inf=True), ("release", "release_time", "t_release"),
                       doc="kinematic only: time (s) after which the nodes are released and move freely")
    angular_velocity: tuple = key((0.0, 0.0, 0.0), _VEC3,
                                  ("omega", "spin", "angular_speed", "rotation_rate", "twist"),
                                  doc="kinematic only: the nodes also turn at this rate (rad/s) about the axis along "
                                      "it (right-handed) through `pivot`, which moves with `velocity`: a node with "
                                      "rest position X is at `pivot + velocity t + R(angular_velocity t) (X - pivot)` "
                                      "(R: the rotation by |angular_velocity| t), exactly, every step; released at "
                                      "`until`, it leaves with that motion's velocity `velocity + angular_velocity x "
                                      "(x - pivot - velocity t)`")
    pivot: tuple | None = key(None, _VEC3, ("axis_point", "origin", "center", "centre"),
                              doc="kinematic only: a point (m) on the rotation's axis at t = 0",
                              default_text="the centre of the region")
    path: tuple = key((), Keyframes(), ("keyframes", "displacements"),
                      doc="kinematic only, instead of `velocity` and `angular_velocity`: the region's displacement "
                          "[t, dx, dy, dz] (s, m) at given times, linear in between (a displacement of zero at t = 0 "
                          "is implied before the first), held at the last after it", default_text="none",
                      range_text="t >= 0, increasing; [0, 0, 0] at t = 0")
    name: str = key("", Text(nonempty=True), doc="name in messages", default_text='`"constraint<i>"`',
                    range_text="non-empty, unique")

    def check_keys(self, given) -> None:
        """The region is not empty; a fixed constraint takes none of the motion's keys; a path
        replaces the velocities and starts from where the region is."""
        if not all(a < b for a, b in zip(self.region_min, self.region_max)):
            raise KeyProblem("region_max", f"must be > {{table}}.region_min = {format_value(self.region_min)} in every "
                             "component", self.region_max)
        if self.type == "fixed":
            for name in ("velocity", "until", "angular_velocity", "pivot", "path"):
                if name in given:
                    raise KeyProblem(name, 'only for type = "kinematic" (this constraint is "fixed")', given[name])
        if self.path:
            for name in ("velocity", "angular_velocity", "pivot"):
                if name in given:
                    raise KeyProblem(name, "give a path or a velocity, not both", given[name])
            if self.path[0][0] == 0 and any(self.path[0][1:]):
                raise KeyProblem("path", "must start from [0, 0, 0] at t = 0 (the region's rest position)",
                                 self.path)

    def displacement_at(self, time: float) -> np.ndarray:
        """The prescribed translation at `time` (not past `until`): velocity t, or the path's."""
        t = min(time, self.until)
        if not self.path:
            return t * np.asarray(self.velocity, dtype=np.float64)
        k = np.asarray(self.path, dtype=np.float64)
        if k[0, 0] > 0:
            k = np.vstack([np.zeros(4), k])
        return np.array([np.interp(t, k[:, 0], k[:, j]) for j in (1, 2, 3)])

    def velocity_over(self, time: float, dt: float) -> np.ndarray:
        """The constant velocity that moves the region along its path from `time` to `time + dt`."""
        return (self.displacement_at(time + dt) - self.displacement_at(time)) / dt

    def pivot_point(self) -> np.ndarray:
        if self.pivot is not None:
            return np.asarray(self.pivot, dtype=np.float64)
        return 0.5 * (np.asarray(self.region_min, dtype=np.float64) + np.asarray(self.region_max, dtype=np.float64))

    def moved(self, X: np.ndarray, time: float) -> np.ndarray:
        """Where the constraint has moved rest points X by `time` (the class docstring's rigid
        motion; a fixed constraint's points stay), on the host: what sim.terms.inertia does to its
        nodes on the device, with R by Rodrigues' formula as sim.rigid.rotation."""
        X = np.asarray(X, dtype=np.float64)
        if self.type != "kinematic":
            return X.copy()
        w = np.asarray(self.angular_velocity, dtype=np.float64) * time
        theta = float(np.linalg.norm(w))
        R = np.eye(3)
        if theta > 0.0:
            k = w / theta
            K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
            R += np.sin(theta) * K + (1.0 - np.cos(theta)) * (K @ K)
        if self.path:
            return X + self.displacement_at(time)
        pivot = self.pivot_point()
        return pivot + time * np.asarray(self.velocity, dtype=np.float64) + (X - pivot) @ R.T


def constrained_nodes(X: np.ndarray, constraints: list[Constraint]):
    """Per-node bc kind, prescribed velocity, release time, angular velocity and pivot (later
    constraints win): Body.set_bc's arguments."""
    n = len(X)
    kind = np.full(n, FREE, np.int32)
    vel, omega, pivot = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    until = np.full(n, np.inf)
    for c in constraints:
        inside = np.all((X >= np.asarray(c.region_min)) & (X <= np.asarray(c.region_max)), axis=1)
        moving = c.type == "kinematic"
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
