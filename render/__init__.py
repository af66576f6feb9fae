"""Headless rendering of fragment files: camera, Taichi rasteriser, shading, image I/O, comparison.
Reads frame files; never imports sim internals; never calls ti.init."""
