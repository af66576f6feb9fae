"""From a shape to a tet mesh: signed distance functions of the built-in shapes, 2D outlines,
closed triangle surfaces as solids, and the lattice mesher (isosurface stuffing)."""
