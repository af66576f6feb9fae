"""fissure: physically based fracture for computer graphics (docs/api.md).

    import fissure
    scene = fissure.load("slab", preset="quick")
    run = fissure.run(scene, "out/slab", force=True)

The installed package is this repository: fissure.app (the command line, scene files, runs and
all I/O), fissure.sim (the physics on arrays) and fissure.render (the renderer). Importing
fissure imports nothing heavy; Taichi starts with the first run."""
import os

# Taichi prints a banner on import; our stdout and stderr belong to the user.
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "False")
# One BLAS thread: numpy's threaded OpenBLAS fights Taichi's worker threads (the solver's dense
# coarse inverse ran ~50x slower) and would make results depend on the core count.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

API = ("Run", "RunFailed", "Scene", "UserError", "load", "open_run", "run", "scenes")
GOLDEN = {"make_golden": "make", "check_golden": "check", "assert_golden": "assert_golden"}
__all__ = [*API, *GOLDEN, "sweep"]


def __getattr__(name):
    # (fissure.app.api and fissure.app.golden on first use: `import fissure.sim.x` stays light)
    if name in API:
        from fissure.app import api

        return getattr(api, name)
    if name in GOLDEN:
        from fissure.app import golden

        return getattr(golden, GOLDEN[name])
    if name == "sweep":
        from fissure.app.sweep import sweep

        return sweep
    raise AttributeError(f"module 'fissure' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + __all__)
