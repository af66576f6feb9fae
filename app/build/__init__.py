"""Scene inputs into simulation arrays: shapes, meshes and their cache, images, surface files."""
