"""fissure's user-facing layer: CLI, scene files, the pipeline, all I/O and the one ti.init."""
import os

# Taichi prints a banner on import; our stdout and stderr belong to the user.
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "False")
# One BLAS thread: numpy's threaded OpenBLAS fights Taichi's worker threads (the solver's dense
# coarse inverse ran ~50x slower) and would make results depend on the core count.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
