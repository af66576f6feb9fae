"""Device state of one LDEM specimen and the explicit time loop (Kosteski et al. 2024 eq. 11).

Precision: displacements u are stored, never positions, and bar strains are formed without
cancellation (kernels.bar_strain), so f32 resolves the lattice's 1e-4 strains to ~1e-7 relative;
work and energy sums are always f64. f64 everywhere is available (tests, `--precision f64`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import taichi as ti

from fissure.sim.errors import BlowUp, SimInputError
from fissure.sim.ldem import kernels
from fissure.sim.ldem.lattice import Lattice

# Below this many bars a launch per step costs more than the step: run chunks of steps in one
# single-threaded launch instead (kernels.step_serial).
SERIAL_MAX_BARS = 12000
# Work increments are summed per node in the working precision for at most this many steps, then
# added to f64 totals: f32 then loses < 1e-5 of the work.
FLUSH_STEPS = 128


@dataclass(frozen=True)
class Constraints:
    """Boundary conditions per node and DOF: `free` 1/0, held DOFs follow drive * lambda(t).
    Probes are named weighted sums of support reactions (e.g. the load on the top platen)."""

    free: np.ndarray  # (n, 3) 0/1
    drive: np.ndarray  # (n, 3)
    probes: dict = field(default_factory=dict)  # name -> (nodes (k,), weights (k, 3))


@dataclass(frozen=True)
class Loading:
    dt: float  # time step [s]
    damping: float  # D_f of C = D_f M [1/s]
    rate: float  # d lambda / dt after the ramp [m/s]
    t_ramp: float = 0.0  # half-cosine ramp of the loading velocity [s]


def real_dtype():
    return ti.lang.impl.get_runtime().default_fp


@ti.data_oriented
class LdemSolver:
    """Nodes (u, v, mass, constraints) and bars (ends, type, eps_p, kappa) of one specimen."""

    def __init__(self, lat: Lattice, eps_p: np.ndarray, cons: Constraints, load: Loading,
                 serial_max_bars: int = SERIAL_MAX_BARS):
        n, nb = lat.n_nodes, lat.n_bars
        eps_p = np.asarray(eps_p, dtype=np.float64)
        if eps_p.shape != (nb,) or not np.all(np.isfinite(eps_p)) or np.any(eps_p <= 0):
            raise SimInputError(f"eps_p: expected {nb} positive finite values, got shape {eps_p.shape}")
        if cons.free.shape != (n, 3) or cons.drive.shape != (n, 3):
            raise SimInputError(f"constraints: free/drive must be ({n}, 3)")
        if not (load.dt > 0 and load.damping >= 0 and np.isfinite(load.rate) and load.t_ramp >= 0):
            raise SimInputError(f"loading {load}: expected dt > 0, damping >= 0, finite rate, t_ramp >= 0")
        self.lat, self.load = lat, load
        # by size only, never by thread count, so --workers cannot change a result
        self.serial = nb <= serial_max_bars
        fp = real_dtype()
        self.fp = fp
        npfp = np.float32 if fp == ti.f32 else np.float64
        mat = lat.material

        self.u = ti.Vector.ndarray(3, fp, n)
        self.v = ti.Vector.ndarray(3, fp, n)
        self.reac = ti.Vector.ndarray(3, fp, n)
        self.acc = ti.Vector.ndarray(2, fp, n)
        self.mass = ti.ndarray(fp, n)
        self.bar_j = ti.ndarray(ti.i32, nb)
        self.bar_s = ti.Vector.ndarray(2, fp, nb)
        self.force = ti.Vector.ndarray(3, fp, nb)
        self.own_ptr = ti.ndarray(ti.i32, n + 1)
        self.in_ptr = ti.ndarray(ti.i32, n + 1)
        self.in_bar = ti.ndarray(ti.i32, max(nb, 1))
        nt = len(lat.type_length)
        if nt > kernels.TYPE_MASK + 1 or n >= 1 << (31 - kernels.TYPE_BITS):
            raise SimInputError(f"lattice too large for the packed bar layout: {n} nodes, {nt} bar types")
        self.tab = ti.Vector.ndarray(6, fp, nt)

        d0 = lat.type_offset.astype(np.float64) * (mat.L / 2.0)
        k_r = np.array([mat.k_r(length) for length in lat.type_length])
        self.tab.from_numpy(np.column_stack([d0, lat.type_length, mat.E * lat.type_area, k_r]).astype(npfp))
        self.mass.from_numpy(lat.mass.astype(npfp))
        self.bar_j.from_numpy(((lat.bars[:, 1].astype(np.int64) << kernels.TYPE_BITS) | lat.bar_type).astype(np.int32))
        # kappa starts at eps_p: below it the law is elastic whatever the history.
        self.bar_s.from_numpy(np.column_stack([eps_p, eps_p]).astype(npfp))
        self.own_ptr.from_numpy(lat.own_ptr.astype(np.int32))
        self.in_ptr.from_numpy(lat.in_ptr.astype(np.int32))
        if nb:
            self.in_bar.from_numpy(lat.in_bar.astype(np.int32))
        self._set_classes(cons)
        for arr in (self.u, self.v, self.reac, self.force, self.acc):
            arr.fill(0)

        self.eps_p = eps_p
        self.k_r = k_r
        self.t = 0.0
        self.steps = 0
        self._since_flush = 0
        self._seg_step, self._seg_lam0, self._seg_rate, self._seg_ramp = 0, 0.0, load.rate, load.t_ramp
        blocks = -(-n // kernels.ENERGY_BLOCK)
        self._work_part = ti.ndarray(ti.f64, (blocks, 2))
        self._work_part.fill(0)
        self._bar_part = ti.ndarray(ti.f64, (blocks, 2))
        self._node_part = ti.ndarray(ti.f64, (blocks, 3))
        self._set_probes(cons.probes)

    def _set_classes(self, cons: Constraints) -> None:
        """Nodes with the same (free, drive, record) share one boundary class."""
        record = np.zeros(len(cons.free))
        record[np.any(cons.drive != 0, axis=1)] = 1.0
        for idx, _ in cons.probes.values():
            record[np.asarray(idx, dtype=np.int64)] = 1.0
        rows = np.column_stack([cons.free, cons.drive, record])
        table, cls = np.unique(rows, axis=0, return_inverse=True)
        npfp = np.float32 if self.fp == ti.f32 else np.float64
        self.bc = ti.Vector.ndarray(7, self.fp, len(table))
        self.bc.from_numpy(table.astype(npfp))
        self.node_c = ti.ndarray(ti.i32, len(cls))
        self.node_c.from_numpy(cls.reshape(-1).astype(np.int32))

    def _set_probes(self, probes: dict) -> None:
        self.probe_names = list(probes)
        nodes, groups, weights = [], [], []
        for g, name in enumerate(self.probe_names):
            idx, w = probes[name]
            idx = np.asarray(idx, dtype=np.int32)
            nodes.append(idx)
            groups.append(np.full(len(idx), g, np.int32))
            weights.append(np.broadcast_to(np.asarray(w, dtype=np.float64), (len(idx), 3)))
        k = int(sum(len(a) for a in nodes))
        self._probe_nodes = ti.ndarray(ti.i32, max(k, 1))
        self._probe_group = ti.ndarray(ti.i32, max(k, 1))
        self._probe_w = ti.Vector.ndarray(3, self.fp, max(k, 1))
        self._probe_out = ti.ndarray(ti.f64, max(len(self.probe_names), 1))
        if k:
            npfp = np.float32 if self.fp == ti.f32 else np.float64
            self._probe_nodes.from_numpy(np.concatenate(nodes))
            self._probe_group.from_numpy(np.concatenate(groups))
            self._probe_w.from_numpy(np.concatenate(weights).astype(npfp))
        else:
            self._probe_nodes.fill(0)
            self._probe_group.fill(0)
            self._probe_w.fill(0)

    def _args(self):
        return (self.u, self.v, self.own_ptr, self.bar_j, self.bar_s, self.tab, self.force, self.in_ptr,
                self.in_bar, self.mass, self.node_c, self.bc, self.reac, self.acc)

    def advance(self, nsteps: int) -> None:
        """nsteps central-difference steps. The per-node work windows (working precision) are
        flushed into f64 totals at least every FLUSH_STEPS steps."""
        ld = self.load
        args = self._args()
        done = 0
        while done < nsteps:
            chunk = min(nsteps - done, FLUSH_STEPS - self._since_flush)
            step0 = self.steps + done - self._seg_step
            scal = (ld.dt, ld.damping, self._seg_rate, self._seg_ramp, self._seg_lam0)
            if self.serial:
                kernels.step_serial(*args, step0, *scal, int(chunk))
            else:
                for s in range(0, chunk, kernels.STEPS_PER_LAUNCH):
                    sub = min(kernels.STEPS_PER_LAUNCH, chunk - s)
                    kernels.step_parallel(*args, step0 + s, *scal, sub)
            done += chunk
            self._since_flush += chunk
            if self._since_flush >= FLUSH_STEPS:
                self._energy_pass()
        self.steps += nsteps
        self.t = self.steps * ld.dt

    def load_parameter(self) -> float:
        """lambda(t) of the driven DOFs at the current time (same formula as the kernels)."""
        t, tr, rate = (self.steps - self._seg_step) * self.load.dt, self._seg_ramp, self._seg_rate
        if t < tr:
            lam = rate * (0.5 * t - tr / (2 * np.pi) * np.sin(np.pi * t / tr))
        else:
            lam = rate * (t - 0.5 * tr) if tr > 0 else rate * t
        return self._seg_lam0 + lam

    def set_rate(self, rate: float) -> None:
        """From now on drive at `rate` (no ramp), continuing from the current lambda: a new loading
        segment (unloading, holding, reversing)."""
        self._seg_lam0 = self.load_parameter()
        self._seg_step = self.steps
        self._seg_rate = float(rate)
        self._seg_ramp = 0.0

    def probes(self) -> dict:
        if not self.probe_names:
            return {}
        kernels.probe_sums(self.reac, self._probe_nodes, self._probe_group, self._probe_w, self._probe_out)
        out = self._probe_out.to_numpy()
        return {name: float(out[g]) for g, name in enumerate(self.probe_names)}

    def _energy_pass(self) -> None:
        kernels.energy_partials(self.u, self.v, self.own_ptr, self.bar_j, self.bar_s, self.tab, self.mass,
                                self.acc, self._work_part, self._bar_part, self._node_part)
        self._since_flush = 0

    def energies(self) -> dict:
        """E_K, E_S, U_D, external and damping work [J], each summed in a fixed order."""
        self._energy_pass()
        bar = self._bar_part.to_numpy().sum(axis=0)
        node = self._node_part.to_numpy().sum(axis=0)
        out = dict(EK=float(node[0]), ES=float(bar[0]), UD=float(bar[1]), W_ext=float(node[1]),
                   W_damp=float(node[2]))
        if not all(np.isfinite(list(out.values()))):
            raise BlowUp(f"LDEM blow-up at step {self.steps} (t = {self.t:.6g} s): non-finite energy {out}")
        return out

    def kappa(self) -> np.ndarray:
        """Largest tensile strain each bar has seen."""
        return self.bar_s.to_numpy()[:, 1].astype(np.float64)

    def damage(self) -> np.ndarray:
        """Per bar: 0 intact, (0, 1) softening (1 - secant stiffness / initial), 1 broken."""
        kappa = self.kappa()
        eps_r = self.k_r[self.lat.bar_type] * self.eps_p
        soft = np.clip((eps_r - kappa) / (eps_r - self.eps_p), 0.0, 1.0) * self.eps_p / np.maximum(kappa, 1e-300)
        return np.where(kappa <= self.eps_p, 0.0, np.where(kappa >= eps_r, 1.0, 1.0 - soft))

    def dissipated_fraction(self) -> np.ndarray:
        """Per bar: the share of its fracture energy G_f A* already dissipated (0 intact, 1 broken);
        the same integral of the bilinear law as kernels.damage_dissipated."""
        kappa, ep = self.kappa(), self.eps_p
        er = self.k_r[self.lat.bar_type] * ep
        k = np.clip(kappa, ep, er)
        span = er - ep
        work = 0.5 * ep * ep + ep * (span * span - (er - k) ** 2) / (2 * span)
        return np.clip((work - 0.5 * ep * (er - k) / span * k) / (0.5 * ep * er), 0.0, 1.0)

    def displacement(self) -> np.ndarray:
        return self.u.to_numpy().astype(np.float64)

    def velocity(self) -> np.ndarray:
        return self.v.to_numpy().astype(np.float64)
