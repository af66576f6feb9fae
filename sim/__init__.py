"""Physics on arrays: meshes, edge graphs, FEM, fracture, topology, integrators, LDEM.
Never imports `app` or `render`; never calls ti.init."""
