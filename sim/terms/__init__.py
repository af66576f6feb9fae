"""Energy terms of the implicit solve (the energy seam, README "How it works"): inertia and other
node terms (sim.terms.inertia), tet terms summed into a tet law (sim.terms.elastic.law). The
solver (sim.solver) sees only these interfaces."""
