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


# a command that needs its own process: other Taichi settings than the host's first run
FRESH_FLAGS = ("--threads", "--arch", "--precision", "--version")


def run_fissure(*args, cwd=None, timeout=600, env=None, fresh=False):
    """Run the CLI as `python -m fissure.app ARGS` would; returns CompletedProcess with text
    stdout/stderr. By default in this worker's long-lived CLI host (tests/cli_host.py), which
    skips a fresh process's start; in a fresh process with `fresh=True`, with `env`, or for the
    flags that set up Taichi."""
    args = [str(a) for a in args]
    if fresh or env is not None or any(a.split("=")[0] in FRESH_FLAGS for a in args):
        full_env = dict(os.environ)
        full_env.update(env or {})
        return subprocess.run([sys.executable, "-m", "fissure.app", *args], cwd=cwd or ROOT, capture_output=True,
                              text=True, timeout=timeout, env=full_env)
    return _host().run(args, str(cwd or ROOT), timeout)


class _CliHost:
    """The client of tests/cli_host.py (started on first use, restarted if it dies or times out)."""

    def __init__(self):
        import atexit
        import tempfile

        read, write = os.pipe()
        self.log = tempfile.TemporaryFile()
        self.proc = subprocess.Popen([sys.executable, str(ROOT / "tests" / "cli_host.py"), str(write)],
                                     stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=self.log,
                                     pass_fds=(write,), cwd=ROOT, text=True)
        os.close(write)
        self.replies = os.fdopen(read, "r", encoding="utf-8")
        atexit.register(self.close)

    def run(self, args: list, cwd: str, timeout: float) -> subprocess.CompletedProcess:
        import json
        import select

        self.proc.stdin.write(json.dumps({"args": args, "cwd": cwd}) + "\n")
        self.proc.stdin.flush()
        ready, _, _ = select.select([self.replies], [], [], timeout)
        line = self.replies.readline() if ready else ""
        if not line:
            self.close()
            if ready:
                self.log.seek(0)
                raise RuntimeError(f"the CLI host died running {args}: {self.log.read().decode()[-2000:]}")
            raise subprocess.TimeoutExpired(["fissure", *args], timeout)
        reply = json.loads(line)
        return subprocess.CompletedProcess(["fissure", *args], reply["returncode"], reply["stdout"], reply["stderr"])

    def close(self) -> None:
        """End of input: the host exits as a process does (Taichi writes its kernel cache then)."""
        global _the_host
        if _the_host is self:
            _the_host = None
        if self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


_the_host = None


def _host() -> _CliHost:
    global _the_host
    if _the_host is None or _the_host.proc.poll() is not None:
        _the_host = _CliHost()
    return _the_host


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
