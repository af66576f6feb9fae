"""Contact terms: the ground plane and kinematic colliders (node terms) and contact between
pieces (a stencil term), with their lagged friction."""
