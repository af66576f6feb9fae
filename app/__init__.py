"""fissure's user-facing layer: CLI, scene files, the pipeline, the Python API (app.api), all I/O
and the one ti.init. (The environment Taichi and numpy need is set by the fissure package.)"""
