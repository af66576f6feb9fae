"""fissure's user-facing layer: CLI, scene files, the pipeline, all I/O and the one ti.init."""
