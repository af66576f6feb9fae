"""The Python API (app/api.py, docs/api.md): one package name, the CLI's validation as exceptions,
progress, frames and fragments back, no signal handlers left in the caller's process."""
import json
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

import fissure

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "data" / "tiny.toml"


def test_the_distribution_puts_nothing_at_top_level_but_fissure():
    """Every module of app, sim and render imports under fissure (none as top-level app, sim or
    render), and pyproject's package list holds every package of the repository."""
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {"fissure"} | {"fissure." + ".".join(p.parent.relative_to(ROOT).parts)
                           for top in ("app", "sim", "render") for p in (ROOT / top).rglob("__init__.py")}
    assert listed == found
    code = ("import importlib, pkgutil, sys, fissure\n"
            "for top in ('app', 'sim', 'render'):\n"
            "    package = importlib.import_module('fissure.' + top)\n"
            "    for info in pkgutil.walk_packages(package.__path__, package.__name__ + '.'):\n"
            "        if not info.name.endswith('__main__'):\n"
            "            importlib.import_module(info.name)\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('app', 'sim', 'render')))\n")
    done = subprocess.run([sys.executable, "-c", code], cwd="/", capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"
    # modules imported by name when used (an export format, a term) must be named under fissure too
    for path in (p for top in ("app", "sim", "render") for p in (ROOT / top).rglob("*.py")):
        for name in re.findall(r"""import_module\(f?["']([\w.{}]+)""", path.read_text()):
            assert name.startswith("fissure."), f"{path.relative_to(ROOT)}: import_module({name!r})"


def test_sim_and_render_keep_to_their_layers():
    """docs/architecture.md: sim imports neither app nor render, render does not import sim or app."""
    forbidden = {"sim": ("fissure.app", "fissure.render"), "render": ("fissure.app", "fissure.sim")}
    for top, names in forbidden.items():
        for path in (ROOT / top).rglob("*.py"):
            for line in path.read_text().splitlines():
                match = re.match(r"\s*(?:from|import) (fissure\.\w+)", line)
                assert not (match and match.group(1) in names), f"{path.relative_to(ROOT)}: {line.strip()}"


def test_importing_fissure_starts_nothing_heavy():
    code = ("import sys, fissure; heavy = lambda: [m in sys.modules for m in ('taichi', 'numpy')]; print(*heavy()); "
            "fissure.load('slab'); print('taichi' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], cwd="/", capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "False", "False"]


def test_load_validates_exactly_as_the_command_line(tmp_path):
    with pytest.raises(fissure.UserError) as err:
        fissure.load("slab", set={"materials.slab.strenght": 1e6})
    assert str(err.value) == "slab.toml with --set: materials.slab.strenght = 1e6: unknown key (did you mean 'strength'?)"
    done = subprocess.run([sys.executable, "-m", "fissure.app", "check", "slab", "--set", "materials.slab.strenght=1e6"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and done.stderr.strip() == f"fissure: error: {err.value}"
    with pytest.raises(fissure.UserError, match="nosuch: no such scene file or built-in scene"):
        fissure.load("nosuch")
    with pytest.raises(fissure.UserError, match=r"--frames 0: "):
        fissure.load("slab", frames=0)
    with pytest.raises(fissure.UserError, match="expected a dict of key: value"):
        fissure.load("slab", set="materials.slab.strength=1")
    with pytest.raises(fissure.UserError, match="expected a scene name, a .toml file or a dict"):
        fissure.load(3)


def test_overrides_by_dict_and_by_text_give_the_same_scene():
    by_dict = fissure.load("slab", preset="full", set={"materials.slab.strength": 3e6, "objects.slab.cell_size": 0.05})
    by_text = fissure.load("slab", preset="full", set=["materials.slab.strength=3e6", "objects.slab.cell_size=0.05"])
    assert by_dict.spec.materials["slab"].strength == by_text.spec.materials["slab"].strength == 3e6
    assert by_dict.spec.objects[0].cell_size == 0.05  # the override outranks the preset's cell size
    assert by_dict.preset == "full" and by_dict.name == "slab"


def test_a_scene_dict_is_the_scene_file_it_stands_for(tmp_path):
    table = tomllib.loads(TINY.read_text())
    table["scene"]["name"] = "tiny"
    from_dict = fissure.load(table, folder=TINY.parent)
    from_file = fissure.load(TINY)
    assert table["scene"]["name"] == "tiny" and "frames" in table["scene"]  # the caller's dict is not edited
    assert from_dict.spec.objects == from_file.spec.objects
    assert from_dict.spec.materials == from_file.spec.materials
    assert from_dict.spec.constraints == from_file.spec.constraints
    assert (from_dict.name, from_dict.frames, from_dict.seed) == ("tiny", 3, 3)
    del table["scene"]["name"]
    assert fissure.load(table).name == "scene"


def test_a_run_reports_each_frame_and_gives_its_files_back(tmp_path):
    seen = []
    handler = signal.getsignal(signal.SIGTERM)
    run = fissure.run(TINY, tmp_path / "run", precision="f64", set={"scene.frames": 3},
                      progress=lambda frame, frames, record: seen.append((frame, frames, record["broken_edges"])))
    assert signal.getsignal(signal.SIGTERM) is handler
    summary = run.summary
    assert summary["status"] == "complete" and summary["settings"] == ["scene.frames=3"]
    assert [(f, n) for f, n, _ in seen] == [(0, 3), (1, 3), (2, 3)]
    assert [b for _f, _n, b in seen] == [r["broken_edges"] for r in summary["per_frame"]]
    assert [p.name for p in run.frames] == ["0000.png", "0001.png", "0002.png"]
    last = run.fragments(2)
    assert last.frame == 2 and last.positions.shape[1] == 3 and len(last.faces) > 0
    assert np.array_equal(last.positions, fissure.open_run(run.folder).fragments(2).positions)
    assert run.image(2).shape == (48, 64, 3)
    with pytest.raises(fissure.UserError, match=r"0007.ply: no such file \(the run in .* has frames 0..2\)"):
        run.fragments(7)
    again = fissure.run(TINY, run.folder, precision="f64", resume=True)  # complete: nothing to do
    assert again.summary == summary
    with pytest.raises(fissure.UserError, match="holds a complete run"):
        fissure.run(TINY, run.folder, precision="f64")


def test_an_exception_in_the_callback_stops_the_run_and_keeps_its_frames(tmp_path):
    class Enough(Exception):
        pass

    def stop_after_one(frame, frames, record):
        if frame == 1:
            raise Enough("seen enough")

    with pytest.raises(Enough, match="seen enough"):
        fissure.run(TINY, tmp_path / "run", precision="f64", progress=stop_after_one)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["frames_written"] == 2


def test_run_refuses_what_the_command_line_refuses(tmp_path):
    with pytest.raises(fissure.UserError, match="--arch tpu: expected one of cpu, gpu, auto"):
        fissure.run(TINY, tmp_path / "a", arch="tpu")
    with pytest.raises(fissure.UserError, match="--format png: unknown format"):
        fissure.run(TINY, tmp_path / "b", precision="f64", export=["png"])
    with pytest.raises(fissure.UserError, match="this process runs Taichi as the first run set it"):
        fissure.run(TINY, tmp_path / "c", precision="f32")
    with pytest.raises(fissure.UserError, match="frames: options of load"):
        fissure.run(fissure.load(TINY), tmp_path / "d", frames=2)
    assert not any((tmp_path / name).exists() for name in "abcd")


def test_the_example_of_docs_api_runs(tmp_path):
    """docs/api.md's first example, as a user would run it: a fresh process in an empty folder."""
    text = (ROOT / "docs" / "api.md").read_text()
    example = re.search(r"```python\n(.*?)```", text, flags=re.S).group(1)
    done = subprocess.run([sys.executable, "-c", example], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "fragments" in done.stdout
    assert (tmp_path / "out" / "slab" / "summary.json").is_file()
