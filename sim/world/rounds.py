"""Redistribution rounds (FractureSettings.redistribution_rounds, round_reach): a step in which
edges broke is solved again with its new cracks open, and the edges tested again, within the
step (docs/physics.md "Fracture"). Functions of a World (sim.world.world), which calls
break_and_redistribute after each step's solve."""
from __future__ import annotations

import numpy as np

from fissure.sim.fracture.settings import FractureSettings
from fissure.sim.model.body import FIXED, FREE
from fissure.sim.phases import clock


def break_and_redistribute(world, fs: FractureSettings) -> int:
    """Break the overloaded edges; while some broke, solve the step again with their tets
    weakened and break again, up to `redistribution_rounds` times (with round_reach, each near
    its new breaks only). The load the broken edges
    shed reaches their neighbours within the step (stress waves cross the body in a small
    fraction of dt), so a crack runs on from its first break in the step that started it
    instead of waiting for the next step's load, by which time edges everywhere have passed
    their strength: without the rounds a slowly pulled bar's damage spreads along its length
    when the load per step is comparable to the strengths' scatter. Returns the new breaks."""
    rings = int(np.ceil(fs.round_reach / world.mean_edge_length)) if fs.round_reach > 0 else 0
    before = world.fracture.broken_mask() if rings else None
    with clock.phase("fracture"):
        new = last = world.fracture.update(fs.max_break_fraction)
    if not last or not fs.redistribution_rounds:
        return new
    with clock.span("redistribution_rounds"):
        start = world.solver.step_start()  # x_n, x~, v_n, a_n of the step, which every round solves for again
        for _ in range(fs.redistribution_rounds):
            if not last:
                break
            parent = world.separate_faces()  # the crack opens between rounds, as a crack
            if parent is not None:  # the split reset x_prev to x; the new nodes take their parents' x_n, x~
                carried = tuple(np.concatenate([a, a[parent]]) for a in start)
                if not fs.separation_per_step:  # parents are nodes of the last topology, not the step's start
                    start = carried
                world.solver.set_step_start(*carried)
            step = world.step_index - 1
            if rings:
                broken = world.fracture.broken_mask()
                redo_near(world, step, broken & ~before, rings)
                before = broken  # (a solve breaks nothing)
            else:
                world.solver.redo(step)
            world.check_energy(step, world.time)
            with clock.phase("fracture"):
                last = world.fracture.update(fs.max_break_fraction)
            new += last
            world.redistribution_solves += 1
    return new


def redo_near(world, step: int, broken: np.ndarray, rings: int) -> None:
    """A redistribution round over the free nodes within `rings` rings of tets around the
    `broken` edges (FractureSettings.round_reach): the others are held where they are (their
    velocities, and Newmark's accelerations, kept as the step's solve left them). A round that
    does not converge so is solved again over the whole body."""
    tets = world.body.tets_numpy()
    near = np.zeros(world.body.n_nodes, dtype=bool)
    near[tets[np.isin(world.mesh.T, world.graph.edges[broken])]] = True  # (split nodes by their tet slots)
    for _ in range(rings):
        near[tets[near[tets].any(axis=1)]] = True
    kind = world.body.bc.to_numpy()[: world.body.n_nodes]
    held = (kind == FREE) & ~near
    if not held.any():
        world.solver.redo(step)
        return
    kept = world.body.nodes_numpy(("v", "a"))
    world.body.set_kinds(np.where(held, FIXED, kind).astype(np.int32))
    world.solver.topology_changed()
    try:
        stats = world.solver.redo(step, in_parts=False)
    finally:
        world.body.set_kinds(kind)
        world.solver.topology_changed()
    if not stats.converged and stats.finite:
        world.solver.redo(step)
        return
    now = world.body.nodes_numpy(("v", "a"))
    world.body.set_velocities(np.where(held[:, None], kept["v"], now["v"]))
    world.body.set_accelerations(np.where(held[:, None], kept["a"], now["a"]))
