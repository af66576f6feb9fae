"""Headless rendering of fragment files: camera, Taichi rasteriser, shading, image I/O, comparison.
Reads frame files; never imports sim; never calls ti.init (app does, once).

    render.fragfile    FragmentFrame, write_fragments, read_fragments (the per-frame PLY format)
    render.camera      Camera, Light (and the View projections the kernels use)
    render.style       Style, per-fragment tints
    render.renderer    render_frame, render_file, Renderer (keeps device buffers between frames)
    render.imageio     write_png, read_png
    render.compare     compare_images, check_golden, write_golden_manifest, write_diff
    render.primitives  box, quad, sphere, merge: small meshes as FragmentFrames
    render.errors      FrameFileError, ImageFileError (one line: file and problem)

Importing this package imports nothing heavy; render.renderer (and the kernel modules) import
taichi, render.fragfile and render.compare do not."""
