"""Nodes that only limp tets hold, carried by their neighbours.

A failed tet that was crushed (under a fifth of its rest volume) cannot get its stiffness back
around its shape and stays limp (sim.fracture.edges.harden_debris); it may stay on its piece (a
crumb, sim.fracture.topology.keep_attached). A free node all of whose tets are limp then feels
nothing but gravity and contact: a free mass point on the piece's surface that the tear flings
away and the ground bounces (on the quick slab one such node flew 2.9 m in 21 frames, drawing a
spike across the frame). Such a node is carried instead, after each step, by the nodes of its tets
that something holds: it sits at their mean plus its rest offset from them, and moves at their
mean velocity. Its mass is a crushed tet's share, so the momentum this takes is a crushed tet's;
no sound tet has such a node, so no stress changes."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fissure.sim.model.body import FREE


@dataclass(frozen=True)
class LimpFollowers:
    """The carried nodes, the CSR of the nodes that carry each (offsets [k + 1], ids) and each
    carried node's rest offset from their rest mean."""

    nodes: np.ndarray
    offsets: np.ndarray
    carriers: np.ndarray
    rest_offset: np.ndarray

    @property
    def empty(self) -> bool:
        return not len(self.nodes)


def limp_followers(T: np.ndarray, degradation: np.ndarray, bc: np.ndarray, rest: np.ndarray) -> LimpFollowers:
    """The free nodes that only limp tets (degradation 0) hold, each with the nodes of its tets
    that are not such nodes; a node with none of those (a cluster of crushed tets alone) is left
    free."""
    n = len(bc)
    T = np.asarray(T, dtype=np.int64)
    uses = np.bincount(T.reshape(-1), minlength=n)
    limp = np.repeat(np.asarray(degradation) <= 0.0, 4)
    limp_uses = np.bincount(T.reshape(-1), weights=limp.astype(np.float64), minlength=n)
    carried = (uses > 0) & (limp_uses == uses) & (np.asarray(bc) == FREE)
    if not carried.any():
        return LimpFollowers(np.zeros(0, np.int64), np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)))
    corner_node = T.reshape(-1)
    tet_of = np.repeat(np.arange(len(T)), 4)
    mine = carried[corner_node]
    pairs = np.unique(np.stack([np.repeat(corner_node[mine], 4), T[tet_of[mine]].reshape(-1)], axis=1), axis=0)
    pairs = pairs[~carried[pairs[:, 1]]]  # carriers: nodes something holds
    nodes, counts = np.unique(pairs[:, 0], return_counts=True)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    mean_rest = np.add.reduceat(rest[pairs[:, 1]], offsets[:-1], axis=0) / counts[:, None] if len(nodes) else np.zeros((0, 3))
    return LimpFollowers(nodes, offsets, pairs[:, 1], rest[nodes] - mean_rest)


def carry(followers: LimpFollowers, x: np.ndarray, v: np.ndarray) -> None:
    """x and v of the carried nodes from their carriers (in place)."""
    counts = np.diff(followers.offsets)[:, None]
    start = followers.offsets[:-1]
    x[followers.nodes] = np.add.reduceat(x[followers.carriers], start, axis=0) / counts + followers.rest_offset
    v[followers.nodes] = np.add.reduceat(v[followers.carriers], start, axis=0) / counts
