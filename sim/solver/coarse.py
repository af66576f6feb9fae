"""Host policy of the two-level preconditioner's coarse space: when to rebuild the aggregates
(node splitting, a released kinematic node, a newly weakened tet) and when to refresh A_c (every
`coarse_refresh_steps` steps and after every rebuild); the work itself is in
sim.solver.aggregates (numpy) and sim.solver.precond (device)."""
from __future__ import annotations

import dataclasses

import numpy as np

from fissure.sim.model.body import FREE, KINEMATIC, fill_leading, leading
from fissure.sim.reduce import BLOCK
from fissure.sim.solver.aggregates import MODES, CoarseLayout, aggregate_grid, coarse_layout, node_aggregates
from fissure.sim.solver.precond import TwoLevel


class CoarseSpace:
    def __init__(self, pre: TwoLevel):
        self.pre = pre
        self.body = pre.system.body
        self.refreshes = 0
        self._raw = np.zeros(0, np.int64)  # raw aggregate labels of the last rebuild
        self._coupled = 0  # pairs in the layout (sim.terms.contact.pieces)
        self.invalidate()

    def configure(self, settings, length_scale: float) -> None:
        self.settings = settings
        self.length_scale = float(length_scale)
        # from the mesh as built, so node splitting during the run does not move the grid
        free = int(self._free_nodes().sum())
        self.target_aggregates = max(settings.coarse_aggregates, free // settings.coarse_nodes_per_aggregate)
        self.refreshes = 0
        self.invalidate()

    def _free_nodes(self) -> np.ndarray:
        return leading(self.body.bc, self.body.n_nodes) == FREE

    def invalidate(self) -> None:
        """Rebuild the aggregates before the next solve."""
        self._layout_nodes = -1
        self._steps_since_refresh = None

    def weak_tets(self) -> np.ndarray:
        return self.body.degradation_numpy() < self.settings.coarse_weak_link

    def stale(self, time: float) -> bool:
        """Node splitting, a released kinematic node or a newly weakened tet since the last build."""
        if self._layout_nodes != self.body.n_nodes or time >= self._next_release:
            return True
        return self.settings.preconditioner == "two_level" and not np.array_equal(self.weak_tets(), self._weak)

    def rebuild(self) -> None:
        """Aggregates of the current topology and boundary conditions (host, numpy)."""
        body, s = self.body, self.settings
        n = body.n_nodes
        nodes = body.nodes_numpy()
        T = body.tets_numpy()
        free = nodes["bc"] == FREE
        self._weak = self.weak_tets()
        layout = None
        if s.preconditioner == "two_level" and free.any():
            target = self.target_aggregates
            for _ in range(4):  # coarser grids until the layout fits the buffers
                grid = aggregate_grid(nodes["rest"][free], self.length_scale, target)
                self._raw = node_aggregates(nodes["rest"], T, *grid, strong=~self._weak)
                layout = coarse_layout(self._raw, T, free)
                if self.pre.fits(layout, body.n_tets):
                    break
                target = max(1, target // 4)
                layout = None
        self._available = layout is not None
        self._coupled = 0
        if self._available:
            layout = self._coupled_layout(T, free, self.pre.system.host_stencils(), plain=layout)
        self.pre.active[None] = 0  # until refresh has factorised A_c
        if layout is None:  # block Jacobi: chunks of consecutive nodes, no coarse modes
            layout = coarse_layout(np.arange(n) // BLOCK, T, np.zeros(n, dtype=bool))
        self.pre.load(layout)
        kin = nodes["bc"] == KINEMATIC
        self._next_release = float(nodes["bc_until"][kin].min()) if kin.any() else np.inf
        self._layout_nodes = n
        self._steps_since_refresh = None

    def couple(self) -> None:
        """Lay the coarse blocks out again over the stencil terms' pairs of this step (found anew
        every step), so pieces pressed together share a coarse component; A_c is then rebuilt.
        Nothing to do without the coarse space, or with no pairs now and none laid out."""
        stencils = self.pre.system.host_stencils()
        if not self._available or (self._coupled == 0 and (stencils is None or not len(stencils))):
            return
        free = self._free_nodes()
        self.pre.load(self._coupled_layout(self.body.tets_numpy(), free, stencils))
        self.pre.active[None] = 0
        self._steps_since_refresh = None

    def _coupled_layout(self, T: np.ndarray, free: np.ndarray, stencils, plain: CoarseLayout | None = None) -> CoarseLayout:
        """The layout over the tets and the pairs' `stencils`, if it fits the buffers; else over
        the tets alone (`plain` if given: A_c then leaves contact out, still a valid preconditioner)."""
        if stencils is not None and len(stencils):
            layout = coarse_layout(self._raw, T, free, stencils)
            if self.pre.fits(layout, self.body.n_tets):
                self._coupled = len(stencils)
                return layout
        self._coupled = 0
        return plain if plain is not None else coarse_layout(self._raw, T, free)

    # -- checkpoints (sim.world.checkpoint) ------------------------------------------------------------
    def snapshot(self) -> dict:
        """The policy's counters and, once built, the layout with the coarse matrix of the last
        refresh (A_c is refreshed only every few steps, from the positions of then)."""
        since = -1 if self._steps_since_refresh is None else self._steps_since_refresh
        out = {"refreshes": self.refreshes, "layout_nodes": self._layout_nodes, "steps_since_refresh": since}
        if self._layout_nodes < 0:
            return out  # rebuilt before the next solve
        pre, lay = self.pre, self.pre.layout
        out.update({"available": self._available, "next_release": self._next_release, "weak": self._weak,
                    "coupled": self._coupled, "raw": self._raw,
                    "active": pre.active[None], "node_s": leading(pre.node_s, self._layout_nodes),
                    "node_r": leading(pre.node_r, self._layout_nodes), "agg_W": leading(pre.agg_W, lay.n_aggregates),
                    "block_values": leading(pre.block_values, MODES * MODES * lay.n_blocks)})
        out.update({f"layout.{f.name}": getattr(lay, f.name) for f in dataclasses.fields(CoarseLayout)})
        return out

    def restore(self, state: dict) -> None:
        self.invalidate()
        self.refreshes = int(state["refreshes"])
        if int(state["layout_nodes"]) < 0:
            return
        pre = self.pre
        pre.load(CoarseLayout(**{f.name: _stored(state[f"layout.{f.name}"]) for f in dataclasses.fields(CoarseLayout)}))
        for name in ("node_s", "node_r", "agg_W", "block_values"):
            fill_leading(getattr(pre, name), state[name], state[name].dtype)
        # the factor is not stored: factorising the stored blocks again gives the same one
        pre.active[None] = int(state["active"]) if int(state["active"]) and pre.factorise() else 0
        self._available = bool(state["available"])
        self._next_release = float(state["next_release"])
        self._weak = np.asarray(state["weak"])
        self._coupled = int(state["coupled"])
        self._raw = np.asarray(state["raw"])
        self._layout_nodes = int(state["layout_nodes"])
        since = int(state["steps_since_refresh"])
        self._steps_since_refresh = None if since < 0 else since

    def refresh_due(self) -> bool:
        """Whether this step refreshes A_c (counts the step when it does not)."""
        due = self._steps_since_refresh is None or self._steps_since_refresh + 1 >= self.settings.coarse_refresh_steps
        if not due:
            self._steps_since_refresh += 1
        return due

    def refresh(self) -> None:
        """Rigid modes at the current positions and A_c from the current assembly, factorised."""
        self._steps_since_refresh = 0
        if not self._available:
            return
        n = self.body.n_nodes
        x = self.body.x.to_numpy()[:n].astype(np.float64)
        # a blown-up state (NaN positions) runs on block Jacobi until the step reports it
        ok = bool(np.isfinite(x).all())
        if ok:
            self.pre.set_basis(x, self.body.bc.to_numpy()[:n] == FREE)
            self.pre.assemble(self.pre.layout.n_blocks, self.body.n_tets)
            ok = self.pre.factorise()
        self.pre.active[None] = 1 if ok else 0
        self.refreshes += 1


def _stored(value: np.ndarray):
    """A layout field as stored (0-d arrays are its counts)."""
    return int(value) if np.ndim(value) == 0 else np.asarray(value)
