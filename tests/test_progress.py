"""Progress inside a frame: a frame that runs longer than a few seconds shows its steps (step k of
n, Newton and CG iterations so far), a terminal's line redrawn, a log's rate-limited; a first step
that is still running after a moment says it compiles the kernels; and `fissure` called in-process
gives the caller's SIGTERM handler back."""
import io
import time

from fissure.app.run import progress as progress_module
from fissure.app.run.progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_long_frame_shows_its_steps_and_a_short_one_does_not():
    log = io.StringIO()
    p = Progress(10, "slab", stream=log)
    p.step(3, 1, 8, 2, 40, frame_start=time.perf_counter())  # a fresh frame: silent
    assert log.getvalue() == ""
    long_ago = time.perf_counter() - 10.0
    p.step(3, 2, 8, 5, 120, frame_start=long_ago)
    p.step(3, 3, 8, 7, 160, frame_start=long_ago)  # within STEP_LINE_EVERY_S of the last line: not in a log
    lines = log.getvalue().splitlines()
    assert len(lines) == 1 and lines[0].startswith("slab: frame 3 step 2/8, 5 Newton / 120 CG iterations, 10.")
    tty = Terminal()
    p = Progress(10, "slab", stream=tty)
    p.step(3, 2, 8, 5, 120, frame_start=long_ago)
    p.step(3, 3, 8, 7, 160, frame_start=long_ago)  # a terminal redraws every step
    assert tty.getvalue().count("\r") == 2 and "step 3/8, 7 Newton / 160 CG" in tty.getvalue()
    quiet = io.StringIO()
    Progress(10, "slab", quiet=True, stream=quiet).step(3, 2, 8, 5, 120, frame_start=long_ago)
    assert quiet.getvalue() == ""


def test_a_first_step_that_takes_a_while_says_it_compiles_the_kernels(monkeypatch):
    monkeypatch.setattr(progress_module, "COMPILE_NOTE_AFTER_S", 0.05)
    log = io.StringIO()
    p = Progress(10, "slab", stream=log)
    with p.compiling("/cache/taichi"):
        time.sleep(0.3)
    assert log.getvalue() == ("slab: compiling kernels for this set of materials and contacts (once: later runs "
                              "load them from /cache/taichi)...\n")
    fast = io.StringIO()
    with Progress(10, "slab", stream=fast).compiling("/cache/taichi"):
        pass  # done before the note is due: nothing
    time.sleep(0.1)
    assert fast.getvalue() == ""


def test_a_set_of_kernels_is_compiled_once_per_cache_and_key(tmp_path):
    """The compile note shows only for a set of kernels the cache folder has not recorded: a run's
    law and terms, precision, arch, threads and the kernels' source make its key."""
    from types import SimpleNamespace

    from fissure.app.run import kernel_sets

    def key(law=("stable_neohookean",), terms=("ground",), precision="f32", threads=2):
        world = SimpleNamespace(device=SimpleNamespace(law=SimpleNamespace(names=law), terms=dict.fromkeys(terms)))
        return kernel_sets.kernel_set(world, SimpleNamespace(precision=precision, arch="x64", threads=threads))

    slab = key()
    others = {key(law=("stable_neohookean", "fibre")), key(terms=("ground", "colliders")), key(precision="f64"),
              key(threads=1)}
    assert slab == key() and slab not in others and len(others) == 4
    assert not kernel_sets.compiled(str(tmp_path), slab)
    kernel_sets.record(str(tmp_path), slab)
    kernel_sets.record(str(tmp_path), slab)
    assert kernel_sets.compiled(str(tmp_path), slab)
    assert not any(kernel_sets.compiled(str(tmp_path), k) for k in others)
    assert (tmp_path / kernel_sets.RECORD).read_text() == slab + "\n"
    kernel_sets.record(str(tmp_path / "missing" / "folder"), slab)  # an unwritable cache: no error


def test_the_command_called_in_process_gives_back_the_callers_sigterm_handler():
    import signal

    from fissure.app.cli.main import main

    def mine(signum, frame):
        pass

    earlier = signal.signal(signal.SIGTERM, mine)
    try:
        assert main(["scenes"]) == 0
        assert signal.getsignal(signal.SIGTERM) is mine
    finally:
        signal.signal(signal.SIGTERM, earlier)
