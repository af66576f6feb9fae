"""Energy terms of the implicit solve (the energy seam, README "How it works"): inertia and other
node terms (sim.energies.inertia), tet terms summed into a tet law (sim.energies.law). The
solver (sim.solver) sees only these interfaces."""
