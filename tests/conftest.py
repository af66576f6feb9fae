"""One Taichi init per test process (CPU, f64 for the validation tests), kernel cache in a stable
folder. CLI tests run `fissure` in the worker's CLI host (tests/cli_host.py: one f32 process that
runs command lines one after another) or, where a fresh process matters, as a subprocess. The suite runs in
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


@pytest.fixture(scope="session")
def golden_run(tmp_path_factory):
    """`golden_run(scene)`: the run folder of exactly what makes the scene's goldens
    (assets/golden/make_golden.golden_args), run once per worker. The golden test and the scene's
    physics test read the same run; both carry `xdist_group(f"golden_{scene}")` so that one
    worker runs them. Readers must not change the folder."""
    import sys

    from helpers import run_fissure

    sys.path.insert(0, str(ROOT / "assets" / "golden"))
    from make_golden import golden_args

    runs = {}

    def run(scene: str) -> Path:
        if scene not in runs:
            out = tmp_path_factory.mktemp("golden") / scene
            done = run_fissure(*golden_args(scene), "--out", out)
            assert done.returncode == 0, done.stderr
            runs[scene] = out
        return runs[scene]

    return run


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
