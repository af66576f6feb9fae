"""A run of a scene: the frame loop (pipeline) with its guards, progress, checkpoints and outputs,
the per-frame fragment files, the render settings and collider meshes, the [measure] numbers, and
the authoring preview."""
