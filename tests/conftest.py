"""One Taichi init per test process (CPU, f64 for the validation tests), kernel cache in a stable
folder. CLI tests run `fissure` as a subprocess, so they get their own init. The suite runs in
pytest-xdist workers, one per core (pyproject.toml), each test file in one worker so that a
module's fixtures are built once; each worker's kernels get its share of the cores, at least two."""
import os
from pathlib import Path

import pytest

import fissure.app  # noqa: F401  (quiets Taichi's import banner before any test module imports taichi)

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session", autouse=True)
def taichi_runtime():
    from fissure.app.runtime import init_taichi

    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    cores = os.cpu_count() or 1
    share = max(2, cores // workers)
    threads = None if share >= cores else share
    return init_taichi(arch="cpu", threads=threads, precision="f64")


GOLDEN_RUNS_AT_ONCE = 3  # a golden run is mostly its process's start, one thread's work: they overlap well


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(items):
    """Every test marked `golden(scene)` goes to one xdist worker (group "goldens"), whose
    golden_run starts all their runs at once."""
    for item in items:
        if item.get_closest_marker("golden") is not None and item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group("goldens"))


@pytest.fixture(scope="session")
def golden_run(request, tmp_path_factory):
    """`golden_run(scene)`: the run folder of exactly what makes the scene's goldens
    (assets/golden/make_golden.golden_args). The tests that read one are marked `golden(scene)`
    (the golden test and the scene's physics test read the same run); at the first call every
    such scene of the session starts, GOLDEN_RUNS_AT_ONCE at a time, the one asked for first.
    Readers must not change the folder."""
    import sys

    from helpers import start_fissure

    sys.path.insert(0, str(ROOT / "assets" / "golden"))
    from make_golden import golden_args

    base = tmp_path_factory.mktemp("golden")
    wanted = list(dict.fromkeys(m.args[0] for item in request.session.items for m in item.iter_markers("golden")))
    running, done = {}, {}

    def start_more():  # (one alone until a run is done: with an empty cache it compiles the kernels they share)
        while wanted and len(running) < (GOLDEN_RUNS_AT_ONCE if done else 1):
            scene = wanted.pop(0)
            running[scene] = start_fissure(*golden_args(scene), "--out", base / scene)

    def run(scene: str) -> Path:
        if scene not in done:
            if scene not in running:
                if scene in wanted:
                    wanted.remove(scene)
                running[scene] = start_fissure(*golden_args(scene), "--out", base / scene)
            if done:
                start_more()
            proc = running.pop(scene)
            _out, err = proc.communicate(timeout=900)
            assert proc.returncode == 0, err
            done[scene] = base / scene
            start_more()
        return done[scene]

    yield run
    for proc in running.values():  # (tests deselected after collection)
        proc.kill()
        proc.communicate()


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return ROOT


@pytest.fixture
def load(tmp_path, monkeypatch):
    """Write a scene text as ./slab.toml (so messages start with `slab.toml:`) and load it."""
    from fissure.app.scene.load import load_scene

    monkeypatch.chdir(tmp_path)

    def write_and_load(text, name="slab.toml"):
        (tmp_path / name).write_text(text)
        return load_scene(name)

    return write_and_load
