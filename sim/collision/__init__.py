"""Which surface node touches which surface triangle: the pair search on the device (broad phase
by a hashed grid, narrow phase by exact closest points) and its host reference."""
