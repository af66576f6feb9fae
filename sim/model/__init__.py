"""What a solid is made of, on the host (numpy) and its device state: the tet mesh and its edge
graph, the body's device buffers, materials, fibre fields, regions, impurity maps, edge
strengths and the random fields they draw from."""
