"""fissure's user-facing layer: CLI, scene files, the pipeline, all I/O and the one ti.init."""
import os

# Taichi prints a banner on import; our stdout and stderr belong to the user.
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "False")
