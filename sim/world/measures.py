"""What an engineer reads off a state of the world: each constraint's reaction (the force and
moment with which it holds the body), its prescribed motion so far, the energies and the momenta
(docs/physics.md "Forces and energies"; app writes them to summary.json and curves.csv).

The reaction of a held node i is what the body's equation of motion leaves at it:

    R_i = dE_tets/dx_i + m_i (a_i - g)

(the elastic, fibre and other tet terms' gradient, the node's own weight, and the mass times the
acceleration its prescribed motion gives it: w x (w x r) for a node turning about the moving
pivot, 0 for a translation or a fixed node). Summed over a constraint's held nodes it is the force
the constraint exerts on the body; a static bar hanging from its hold gives its weight, a pulled
bar the force in it. Forces of the ground, colliders and contact on held nodes themselves are
not in it. Host numpy plus one device kernel (IncrementalPotential.tet_forces)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fissure.sim.model.constraints import FIXED, KINEMATIC, Constraint


@dataclass(frozen=True)
class ConstraintLoad:
    """One constraint at one instant: what it holds and how hard."""

    name: str
    nodes: int  # held nodes (0 once a kinematic constraint has released them)
    force: np.ndarray  # f64[3] N, on the body
    moment: np.ndarray  # f64[3] N m, on the body, about `centre`
    centre: np.ndarray  # f64[3] m, the held nodes' centroid now
    displacement: np.ndarray  # f64[3] m, the prescribed translation so far (velocity x time held)
    rotation: np.ndarray  # f64[3] rad, the prescribed rotation vector so far
    work: float = 0.0  # J, done on the body so far (the trapezoidal sum of its power over the steps)


def constraint_of_nodes(rest: np.ndarray, bc: np.ndarray, constraints: list[Constraint]) -> np.ndarray:
    """Per node, the constraint holding it (-1: none): the last whose region holds its rest
    position (as sim.model.constraints.constrained_nodes decides), among nodes still held."""
    owner = np.full(len(rest), -1, dtype=np.int64)
    for k, c in enumerate(constraints):
        inside = np.all((rest >= np.asarray(c.region_min)) & (rest <= np.asarray(c.region_max)), axis=1)
        owner[inside] = k
    owner[~np.isin(bc, (FIXED, KINEMATIC))] = -1
    return owner


def held_acceleration(c: Constraint, x: np.ndarray, time: float) -> np.ndarray:
    """a = w x (w x r), r = x - (pivot + velocity t): the acceleration of the rigid motion that
    constraint c prescribes, at positions x (zero for a fixed or purely translating one)."""
    w = np.asarray(c.angular_velocity, dtype=np.float64)
    if c.type != "kinematic" or not w.any():
        return np.zeros_like(x)
    r = x - (c.pivot_point() + time * np.asarray(c.velocity, dtype=np.float64))
    return np.cross(w, np.cross(w, r))


def _held_reactions(constraints: list[Constraint], time: float, nodes: dict, tet_forces: np.ndarray, gravity):
    """Per constraint k: (k, its held nodes' mask, their positions, their reactions R_i)."""
    owner = constraint_of_nodes(nodes["rest"], nodes["bc"], constraints)
    g = np.asarray(gravity, dtype=np.float64)
    for k, c in enumerate(constraints):
        mine = owner == k
        x = nodes["x"][mine].astype(np.float64)
        m = nodes["mass"][mine].astype(np.float64)[:, None]
        yield k, mine, x, tet_forces[mine] + m * (held_acceleration(c, x, time) - g)


def constraint_loads(constraints: list[Constraint], time: float, nodes: dict, tet_forces: np.ndarray,
                     gravity, work=None) -> list[ConstraintLoad]:
    """Each constraint's reaction (the module docstring) from the nodes' `x, rest, mass, bc` and
    the tet terms' gradient at every node; `work`: what each has done so far (World)."""
    loads = []
    for k, mine, x, R in _held_reactions(constraints, time, nodes, tet_forces, gravity):
        c = constraints[k]
        centre = x.mean(axis=0) if len(x) else np.zeros(3)
        held = min(time, c.until) if c.type == "kinematic" else 0.0
        loads.append(ConstraintLoad(
            c.name or f"constraint{k}", int(mine.sum()), R.sum(axis=0), np.cross(x - centre, R).sum(axis=0), centre,
            c.displacement_at(held) if c.type == "kinematic" else np.zeros(3),
            held * np.asarray(c.angular_velocity, dtype=np.float64),
            0.0 if work is None else float(work[k])))
    return loads


def constraint_powers(constraints: list[Constraint], time: float, nodes: dict, tet_forces: np.ndarray,
                      gravity) -> np.ndarray:
    """f64[C]: the power sum R_i . v_i each constraint puts into the body now (W)."""
    powers = np.zeros(len(constraints))
    for k, mine, _x, R in _held_reactions(constraints, time, nodes, tet_forces, gravity):
        powers[k] = float(np.sum(R * nodes["v"][mine].astype(np.float64)))
    return powers


def energies(nodes: dict, elastic: float, gravity) -> dict:
    """Kinetic sum m v^2 / 2, elastic (the tet terms' energy, degraded), and gravitational
    -sum m g . x (zero at the origin), in J."""
    m = nodes["mass"].astype(np.float64)
    v = nodes["v"].astype(np.float64)
    x = nodes["x"].astype(np.float64)
    return {"kinetic": float(0.5 * np.sum(m * np.einsum("ij,ij->i", v, v))), "elastic": float(elastic),
            "gravity": float(-np.sum(m * (x @ np.asarray(gravity, dtype=np.float64))))}


def momenta(nodes: dict) -> dict:
    """Linear sum m v (kg m/s) and angular sum m x x v about the origin (kg m^2/s)."""
    m = nodes["mass"].astype(np.float64)[:, None]
    v = nodes["v"].astype(np.float64)
    x = nodes["x"].astype(np.float64)
    return {"linear": (m * v).sum(axis=0), "angular": np.cross(x, m * v).sum(axis=0)}
