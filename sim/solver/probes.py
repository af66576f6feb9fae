"""Numpy views of an implicit solve for tests and diagnostics: the incremental potential, its
gradient and Hessian products at the current positions, the preconditioner and the line search
along a given direction, and the elastic energy densities the blow-up guard watches (sim.world).
ImplicitEuler (sim.solver.newton) has these; they read its system, PCG and body."""
import numpy as np

from fissure.sim.model.body import fill_leading


class SolverProbes:
    def energy(self) -> float:
        """E(x) at the current positions."""
        return self.system.energy(self.body.n_nodes, self.body.n_tets)

    def elastic_energy(self) -> float:
        return self.system.elastic_energy(self.body.n_tets)

    def peak_energy_density(self) -> float:
        """The largest elastic energy density of a tet, J/m^3."""
        return self.system.peak_energy_density(self.body.n_tets)

    def densest_tet(self) -> int:
        """The tet holding the largest elastic energy density (the lowest id among equals)."""
        out = np.zeros(self.body.n_tets, dtype=np.float64)
        self.system.energy_densities(self.body.n_tets, out)
        return int(np.argmax(out))

    def gradient(self) -> np.ndarray:
        """grad E at the current x (assembles; the products then use this x's Hessian)."""
        self.system.assemble(self.body.n_nodes, self.body.n_tets)
        return self._numpy(self.system.grad)

    def hessian_product(self, v: np.ndarray) -> np.ndarray:
        """H v with the Hessian of the last assembly."""
        fill_leading(self.pcg.p, v)
        self.system.apply_hessian(self.body.n_nodes, self.body.n_tets, self.pcg.p, self.pcg.Ap)
        return self._numpy(self.pcg.Ap)

    def exact_hessian(self, exact: bool = True) -> None:
        """Products with the unprojected Hessian (finite-difference tests), or the projected one."""
        self.system.project[None] = 0 if exact else 1
        self.inertia.majorise_friction[None] = 0 if exact else 1

    def precondition(self, r: np.ndarray, smooth: float = 1.0) -> np.ndarray:
        """z = smooth * D^-1 r + P A_c^-1 P^T r (smooth = 0: the coarse correction alone)."""
        n, m = self.body.n_nodes, self.body.n_tets
        fill_leading(self.pcg.r, r)
        self.pcg.smooth[None] = smooth
        self.pcg.iteration(n, m, self.pre.layout.n_aggregates, 1)
        self.pcg.smooth[None] = 1.0
        return self._numpy(self.pcg.z)

    def prolong(self, y: np.ndarray) -> np.ndarray:
        """P y for a coarse vector y."""
        pre = self.pre
        buf = np.zeros(max(pre.layout.coarse_dim, 1))
        buf[: len(y)] = y
        pre.prolong(pre.layout.n_aggregates, buf, self.pcg.z)
        return self._numpy(self.pcg.z)

    def line_search_along(self, dx: np.ndarray, tol: float = 0.0) -> float:
        """The line search along a given direction dx from the current x (after gradient())."""
        fill_leading(self.pcg.dx, dx)
        return self.line_search(tol)

    def _numpy(self, field) -> np.ndarray:
        return field.to_numpy()[: self.body.n_nodes].astype(np.float64)
