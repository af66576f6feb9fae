"""Shared test helpers (import as `from helpers import ...`)."""
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def interruptible() -> None:
    """Popen's preexec_fn for a child the test interrupts: Ctrl-C's default action back, which a
    shell leaves ignored in background jobs (and Python then never raises KeyboardInterrupt)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def scene_world(scene: str, preset: str = "golden"):
    """A built-in scene's World in process, as `fissure run` builds it: (spec, inputs, world);
    close the world when done."""
    from fissure.app.build.inputs import build_inputs, build_world
    from fissure.app.scene.load import load_scene

    spec = load_scene(scene).with_overrides(preset=preset)
    inputs = build_inputs(spec)
    world = build_world(spec, inputs)
    return spec, inputs, world


def checkpoint_round_trip(make_world, before: int, after: int):
    """Step a World from `make_world()` `before` steps, store its state (through an .npz, as
    `fissure run` keeps it), step `after` more; restore the stored state into a second World and
    step it `after` steps. Returns (stored, expected, got) world states (sim.world.checkpoint)."""
    import io

    import numpy as np

    from fissure.sim.world.checkpoint import restore_world, world_state

    first = make_world()
    try:
        for _ in range(before):
            first.step()
        stored = io.BytesIO()
        np.savez(stored, **world_state(first))
        for _ in range(after):
            first.step()
        expected = world_state(first)
    finally:
        first.close()
    stored.seek(0)
    saved = dict(np.load(stored))
    second = make_world()  # in the first one's device buffers, which hold its last state
    try:
        restore_world(second, saved)
        for _ in range(after):
            second.step()
        got = world_state(second)
    finally:
        second.close()
    return saved, expected, got


def differing_keys(expected: dict, got: dict) -> list:
    """The keys of two world states whose arrays differ in shape or in any bit."""
    return [k for k in expected if got[k].shape != expected[k].shape or got[k].tobytes() != expected[k].tobytes()]


def run_fissure(*args, cwd=None, timeout=600, env=None):
    """Run the CLI in a fresh process; returns CompletedProcess with text stdout/stderr."""
    full_env = dict(os.environ)
    full_env.update(env or {})
    return subprocess.run(
        [sys.executable, "-m", "fissure.app", *map(str, args)],
        cwd=cwd or ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=full_env,
    )


def crack_measures(tri, fibre, keep=None, plane=(0, 2), pull=(1.0, 0.0)):
    """How a crack lies: `tri` [K, 3, 3] its faces (rest positions), `fibre` a unit vector.
    Returns (the angle in degrees between the pull and the crack's main direction in the plate's
    plane `plane` (two coordinate indices): the principal axis of its area-weighted face centres,
    over the faces `keep` selects (a mask, e.g. away from the grips; all if None); the share of
    crack area whose normal lies within 20 degrees of the fibres' plane)."""
    import numpy as np

    tri = np.asarray(tri, dtype=np.float64)
    centre = tri.mean(axis=1)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(n, axis=1)
    n /= 2 * area[:, None]
    keep = np.ones(len(tri), dtype=bool) if keep is None else keep
    p, w = centre[keep][:, list(plane)], area[keep]
    p = p - (w[:, None] * p).sum(axis=0) / w.sum()
    main = np.linalg.eigh((p.T * w) @ p)[1][:, -1]
    angle = np.degrees(np.arccos(min(1.0, abs(float(main @ np.asarray(pull) / np.linalg.norm(pull))))))
    share = area[np.abs(n @ fibre) < np.sin(np.radians(20.0))].sum() / area.sum()
    return angle, share
