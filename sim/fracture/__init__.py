"""Fracture: edge loads, breaks and degradation on the device (edges), separation, node
splitting and fragments on the host (topology), and loose failed tets flown as rigid chips
(chips)."""
