"""Inputs a hostile or careless user gives, by family: runs at once into one folder, scene names that
escape out/, inputs too large for the memory (tet files, images, frames, LDEM lattices), and
corrupted files (.vtu, .obj, images). Each is answered with exit status 2, exactly one line on
stderr that names the thing, no traceback, and nothing written. Last, the scene reader fuzzed:
any generated bad scene is one line and exit 2 from `fissure check`, never a traceback.

Families tested elsewhere are not repeated here: the lock held in process (test_cli_resume), a
checkpoint cut short (test_cli_resume), a mesh-cache entry cut short (test_cli_shapes), empty or
garbage .vtu files and over-long names (test_cli_run), name rules (test_scene_keys)."""
import contextlib
import io
import os
import struct
import subprocess
import sys
import tempfile
import zlib
from pathlib import Path

import numpy as np
import pytest
from helpers import ROOT, run_fissure

TINY = ROOT / "tests" / "data" / "tiny.toml"
BOX_LINES = 'size = [0.4, 0.1, 0.1]\ncenter = [0.0, 0.2, 0.0]\ncell_size = 0.05'


def fissure(capfd, *args):
    """`fissure ARGS` in this process, with what C libraries write to fd 2 captured too:
    (exit status, stdout, stderr)."""
    from fissure.app.cli.main import main

    capfd.readouterr()
    rc = main([str(a) for a in args])
    out, err = capfd.readouterr()
    return rc, out, err


def assert_refused(result, *names):
    """Exit 2, nothing on stdout, one `fissure: error:` line on stderr that names each of `names`."""
    rc, out, err = result
    assert rc == 2, err
    assert out == "" and "Traceback" not in err
    assert err.count("\n") == 1 and err.startswith("fissure: error: "), err
    for name in names:
        assert str(name) in err, err


def scene_with(tmp_path, replace_box: str = None, extra: str = "", name="bad.toml") -> Path:
    """The tiny bar with its box's lines replaced (a mesh or surface object), plus `extra` text."""
    text = TINY.read_text()
    if replace_box is not None:
        text = text.replace(BOX_LINES, replace_box)
    path = tmp_path / name
    path.write_text(text + extra)
    return path


# --- runs at once into one folder -----------------------------------------------------------------

@pytest.mark.slow
def test_two_runs_started_at_once_into_one_folder_leave_one_whole_run_and_a_one_line_refusal(tmp_path):
    """Both start together, with different seeds: one writes the folder, the other is refused in one
    line (the lock, or the finished run it then finds), and every frame is of the winner's seed.
    Then `render` at a size the renderer cannot hold is refused and leaves the frames as they were."""
    out = tmp_path / "out"
    runs = [subprocess.Popen([sys.executable, "-m", "fissure.app", "run", str(TINY), "--out", str(out), "--quiet",
                              "--seed", str(seed)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True) for seed in (11, 12)]
    results = [(p.wait(timeout=600), p.stdout.read(), p.stderr.read()) for p in runs]
    assert sorted(rc for rc, _, _ in results) == [0, 2], results
    winner = [seed for seed, (rc, _, _) in zip((11, 12), results) if rc == 0][0]
    assert_refused(next(r for r in results if r[0] == 2), f"--out {out}")
    import json

    assert json.loads((out / "summary.json").read_text())["seed"] == winner
    alone = tmp_path / "alone"
    done = run_fissure("run", TINY, "--out", alone, "--quiet", "--seed", winner)
    assert done.returncode == 0, done.stderr
    frames = sorted(p.name for p in (out / "frames").iterdir())
    assert frames == sorted(p.name for p in (alone / "frames").iterdir())
    for name in frames:  # not a mix of the two seeds
        assert (out / "frames" / name).read_bytes() == (alone / "frames" / name).read_bytes()
    before = {p.name: p.read_bytes() for p in (out / "frames").iterdir()}
    done = run_fissure("render", out, "--res", "100000x100000", "--quiet")
    assert_refused((done.returncode, done.stdout, done.stderr), "--res 100000x100000", "2^31")
    assert {p.name: p.read_bytes() for p in (out / "frames").iterdir()} == before


# --- scene names that escape out/ -----------------------------------------------------------------

@pytest.mark.parametrize("name", ["../victim", "/tmp/fissure-victim-abs", "a/../../victim", ".."])
def test_a_scene_name_that_escapes_out_is_refused_with_force_and_touches_nothing(tmp_path, capfd, name, monkeypatch):
    """`--force` with `[scene] name` a path: refused in one line before anything is written or removed,
    so a user's folder that the name points at keeps its files."""
    monkeypatch.chdir(tmp_path / "")
    victim = tmp_path / "victim"
    (victim / "frames").mkdir(parents=True)
    (victim / "summary.json").write_text("{}")
    (victim / "frames" / "0000.png").write_bytes(b"mine")
    scene = scene_with(tmp_path, extra="")
    scene.write_text(scene.read_text().replace("[scene]\n", f'[scene]\nname = "{name}"\n', 1))
    assert_refused(fissure(capfd, "run", scene, "--force", "--quiet"), "scene.name")
    assert (victim / "summary.json").read_text() == "{}" and (victim / "frames" / "0000.png").read_bytes() == b"mine"
    assert not (tmp_path / "out").exists()


# --- memory guards ---------------------------------------------------------------------------------

def _box_tets(n_cells: int):
    """A tet mesh of n_cells^3 cubes, 6 tets each (a Kuhn split), as meshio points and cells."""
    g = np.arange(n_cells + 1, dtype=np.float64) * (0.2 / n_cells)
    X = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    idx = np.arange(len(X)).reshape((n_cells + 1,) * 3)
    c = idx[:-1, :-1, :-1].ravel()
    s = [1, n_cells + 1, (n_cells + 1) ** 2]
    tets = []
    for a, b in ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)):
        p1 = c + s[a]
        p2 = p1 + s[b]
        tets.append(np.stack([c, p1, p2, c + s[0] + s[1] + s[2]], axis=1))
    return X, np.concatenate(tets)


@pytest.mark.parametrize("suffix", [".vtu", ".vtk", ".msh"])
def test_a_tet_mesh_files_tets_are_counted_before_it_is_read(tmp_path, suffix, capfd):
    """A tet file's cells count in the estimate (a 1M-tet .vtu counted as none and peaked at 6 GB
    under --max-memory 300M): 24,000 tets need about 370 MB, refused at 300M, before meshio reads it."""
    import meshio

    from fissure.app.build.mesh_file import tets_in_file

    X, T = _box_tets(20)
    path = tmp_path / f"block{suffix}"
    meshio.write(path, meshio.Mesh(X, [("tetra", T)]), **({"binary": True} if suffix != ".msh" else {}))
    assert tets_in_file(path, "objects[0]") == len(T) == 48000
    scene = scene_with(tmp_path, f'mesh = "{path.name}"')
    assert_refused(fissure(capfd, "check", scene, "--max-memory", "300M"), "48000 tets", "the limit is 0.3 GB")
    rc, out, _ = fissure(capfd, "check", scene, "--max-memory", "1G")
    assert rc == 0 and "resources    48000 tets; the run needs about 0.49 GB" in out


def _png_header_only(path: Path, width: int, height: int, depth: int, colour: int) -> None:
    """A PNG that is its signature and header alone: enough for the estimate, which must refuse it
    before decoding (decoding would fail: it has no pixels)."""
    ihdr = struct.pack(">IIBBBBB", width, height, depth, colour, 0, 0, 0)
    chunk = struct.pack(">I", len(ihdr)) + b"IHDR" + ihdr + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk)


def _jpeg_header_only(path: Path, width: int, height: int) -> None:
    sof = struct.pack(">BHHB", 8, height, width, 3) + b"\x01\x22\x00\x02\x11\x01\x03\x11\x01"
    path.write_bytes(b"\xff\xd8" + b"\xff\xe0" + struct.pack(">H", 16) + b"JFIF\x00" + bytes(9)
                     + b"\xff\xc0" + struct.pack(">H", len(sof) + 2) + sof)


IMPURITY = '\n[[objects.impurity]]\nimage = "{}"\nstrength_scale = 0.5\n'


def _with_image(tmp_path, image_name):
    text = TINY.read_text().replace("cell_size = 0.05\n", "cell_size = 0.05\n" + IMPURITY.format(image_name), 1)
    (tmp_path / "bad.toml").write_text(text)
    return tmp_path / "bad.toml"


@pytest.mark.parametrize("make, limit, expect", [
    # a 16384^2 grey PNG (a 261 KB file): 268 MB decoded and 2.1 GB held as float64 values
    (lambda p: _png_header_only(p / "i.png", 16384, 16384, 8, 0), "1G", "images of 2.42 GB"),
    # 16-bit RGBA at 16384^2: 2.1 GB decoded (it asked for 8 GiB and died in a traceback)
    (lambda p: _png_header_only(p / "i.png", 16384, 16384, 16, 6), "3G", "images of 4.29 GB"),
    (lambda p: _jpeg_header_only(p / "i.png", 30000, 30000), "100G", "is 30000x30000 pixels (at most 16384 on a side)"),
])
def test_an_image_is_counted_from_its_header_before_it_is_decoded(tmp_path, capfd, monkeypatch, make, limit, expect):
    make(tmp_path)
    monkeypatch.setattr("fissure.app.build.images._decode", lambda data: pytest.fail("decoded before it was counted"))
    assert_refused(fissure(capfd, "check", _with_image(tmp_path, "i.png"), "--max-memory", limit), expect)


def test_check_prints_the_images_share_of_the_estimate(tmp_path, capfd):
    import cv2

    cv2.imwrite(str(tmp_path / "band.png"), np.full((100, 200), 128, np.uint8))
    rc, out, err = fissure(capfd, "check", _with_image(tmp_path, "band.png"))
    assert rc == 0, err
    line = next(x for x in out.splitlines() if x.startswith("resources"))
    assert line.endswith("GB, 0.00018 GB of it images")  # 20,000 pixels: a byte decoded, 8 held


@pytest.mark.parametrize("args, expect", [
    (("preview", "slab", "--res", "100000x100000"), "--res 100000x100000: a frame of 100000x100000 with 2x2"),
    (("run", "slab", "--res", "50000x50000"), "--res 50000x50000: a frame of 50000x50000 with 2x2 supersampling is 1e+10"),
    (("ldem", "compression", "--size", "2995"), "--size 2995: a lattice of 599x599x599 modules"),
    (("ldem", "tension", "--size", "200", "--max-memory", "200M"), "needs about 0.255 GB; the limit is 0.2 GB"),
])
def test_frames_and_lattices_too_large_are_refused_before_they_are_allocated(tmp_path, capfd, monkeypatch, args, expect):
    """A frame of more than 2^31 samples wraps the renderer's buffer (preview crashed); a lattice
    is counted from its modules (ldem compression --size 2995 died at 5 GB). Refused before Taichi
    starts, and before any output folder is made."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("fissure.app.runtime.init_taichi", lambda *a, **k: pytest.fail("Taichi started"))
    out = ["--out", str(tmp_path / "o")] if args[0] in ("run", "ldem") else ["--out", str(tmp_path / "o" / "p.png")]
    assert_refused(fissure(capfd, *args, *out), expect)
    assert not (tmp_path / "o").exists() and not (tmp_path / "out").exists()


# --- corrupted files ---------------------------------------------------------------------------------

def _cut_vtu(tmp_path):
    import meshio

    X, T = _box_tets(3)
    meshio.write(tmp_path / "whole.vtu", meshio.Mesh(X, [("tetra", T)]), binary=False)
    data = (tmp_path / "whole.vtu").read_bytes()
    (tmp_path / "cut.vtu").write_bytes(data[: len(data) // 2])
    return scene_with(tmp_path, 'mesh = "cut.vtu"'), "cut.vtu"


def _obj_with(tmp_path, name, vertex):
    """A closed tetrahedron surface with its last vertex replaced."""
    (tmp_path / name).write_text(f"v 0 0 0\nv 0.2 0 0\nv 0 0.2 0\nv {vertex}\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    return scene_with(tmp_path, f'surface = "{name}"\ncenter = [0.0, 0.2, 0.0]\ncell_size = 0.05'), name


def _cut_image(tmp_path, suffix):
    import cv2

    cv2.imwrite(str(tmp_path / f"whole{suffix}"), np.random.default_rng(0).integers(0, 255, (64, 64, 3), np.uint8))
    data = (tmp_path / f"whole{suffix}").read_bytes()
    (tmp_path / f"cut{suffix}").write_bytes(data[: len(data) // 2])
    return _with_image(tmp_path, f"cut{suffix}"), f"cut{suffix}"


def _garbled_png(tmp_path):
    (tmp_path / "garbled.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"garbage" * 20)
    return _with_image(tmp_path, "garbled.png"), "garbled.png"


@pytest.mark.parametrize("make, expect", [
    (_cut_vtu, "cannot read mesh"),
    (lambda p: _obj_with(p, "nan.obj", "nan 0 0.2"), "nan.obj: vertex 3 is not finite ([nan, 0.0, 0.2])"),
    (lambda p: _obj_with(p, "inf.obj", "0 inf 0.2"), "inf.obj: vertex 3 is not finite ([0.0, inf, 0.2])"),
    (lambda p: _obj_with(p, "short.obj", "0 0"), "short.obj"),
    (lambda p: _cut_image(p, ".png"), "as an image (not an image, or truncated or corrupt)"),
    (lambda p: _cut_image(p, ".jpg"), "as an image (not an image, or truncated or corrupt)"),
    (_garbled_png, "as an image (not an image, or truncated or corrupt)"),
])
def test_a_corrupted_input_file_is_one_line_naming_it_and_nothing_else_on_stderr(tmp_path, capfd, make, expect):
    """One line, however the library that reads it complains (libpng and OpenCV print to fd 2
    themselves; trimesh drops non-finite vertices, which read as "an open surface"), and the run
    writes nothing."""
    scene, name = make(tmp_path)
    assert_refused(fissure(capfd, "check", scene), name, expect)
    assert_refused(fissure(capfd, "run", scene, "--out", tmp_path / "o", "--quiet", "--precision", "f64"), name, expect)
    assert not (tmp_path / "o").exists()


def test_a_glb_of_several_meshes_is_merged_as_before_the_finite_check():
    """The check for non-finite vertices reads the file's vertices as they are and leaves trimesh's
    processing load alone: two boxes in one GLB are merged mesh by mesh (a corner they share stays
    two vertices: "pinched" is not merged into one)."""
    trimesh = pytest.importorskip("trimesh")
    from fissure.app.build.surface_file import _load

    with tempfile.TemporaryDirectory() as folder:
        a, b = trimesh.creation.box((1, 1, 1)), trimesh.creation.box((1, 1, 1))
        b.apply_translation((3, 0, 0))
        path = Path(folder) / "two.glb"
        trimesh.Scene([a, b]).export(path)
        V, F = _load(path, "objects[0].surface")
    assert V.shape == (16, 3) and F.shape == (24, 3)


# --- the scene reader, fuzzed -------------------------------------------------------------------------

hypothesis = pytest.importorskip("hypothesis")
st = hypothesis.strategies

# where a value may go in the tiny bar: (table path, key); keys that exist and keys that do not
SLOTS = [("scene", "frames"), ("scene", "fps"), ("scene", "dt"), ("scene", "seed"), ("scene", "name"),
         ("scene", "fram"), ("materials.bar", "E"), ("materials.bar", "nu"), ("materials.bar", "density"),
         ("materials.bar", "strength"), ("materials.bar", "weibull_shape"), ("materials.bar", "youngs"),
         ("objects", "size"), ("objects", "center"), ("objects", "cell_size"), ("objects", "material"),
         ("objects", "shape"), ("objects", "jitter"), ("constraints", "type"), ("constraints", "velocity"),
         ("constraints", "region_min"), ("camera", "position"), ("camera", "fov"), ("render", "res"),
         ("render", "supersample"), ("render", "shadow_map"), ("solver", "newton_tol"), ("nosuch", "key")]

_garbage_text = st.text(st.characters(blacklist_categories=("Cs",)), max_size=12)
_numbers = st.one_of(st.integers(-10**20, 10**20), st.floats(allow_nan=True, allow_infinity=True),
                     st.sampled_from([0, -1, 1e308, -0.0, 5e-324]))
_values = st.recursive(st.one_of(_numbers, _garbage_text, st.booleans()),
                       lambda inner: st.lists(inner, max_size=4), max_leaves=6)


def _toml(value) -> str:
    """A TOML literal of a generated value (strings escaped by JSON's rules, which TOML shares for
    the characters generated; floats as TOML spells nan and inf)."""
    import json
    import math

    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    return "[" + ", ".join(_toml(v) for v in value) + "]"


def _set(text: str, table: str, key: str, literal: str) -> str:
    """The scene text with `key = literal` set in the first [table] / [[table]] (added if none)."""
    for header in (f"[{table}]\n", f"[[{table}]]\n"):
        if header in text:
            head, _, rest = text.partition(header)
            body = "\n".join(line for line in rest.split("\n") if not line.startswith(f"{key} ="))
            return head + header + f"{key} = {literal}\n" + body
    return text + f"\n[{table}]\n{key} = {literal}\n"


@hypothesis.settings(max_examples=60, derandomize=True, deadline=None, database=None,
                     suppress_health_check=list(hypothesis.HealthCheck))
@hypothesis.given(edits=st.lists(st.tuples(st.sampled_from(SLOTS), _values), min_size=1, max_size=3))
def test_any_generated_bad_scene_is_one_line_and_exit_2_never_a_traceback(edits):
    """Wrong types, unknown keys, out-of-range numbers and garbage strings set into the tiny bar's
    keys: `fissure check` (in process) exits 2 with one `fissure: error:` line, or 0 where the
    edit happens to be valid; an exception escaping it fails the test with its traceback."""
    from fissure.app.cli.main import main

    text = TINY.read_text()
    for (table, key), value in edits:
        text = _set(text, table, key, _toml(value))
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "fuzz.toml"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        out, err = io.StringIO(), io.StringIO()
        env = {"FISSURE_CACHE_DIR": folder}
        saved = {k: os.environ.get(k) for k in env}
        os.environ.update(env)
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                rc = main(["check", str(path)])
        finally:
            for k, v in saved.items():
                os.environ.pop(k) if v is None else os.environ.__setitem__(k, v)
    assert rc in (0, 2), err.getvalue()
    if rc == 2:
        lines = err.getvalue().splitlines()
        assert len(lines) == 1 and lines[0].startswith("fissure: error: "), err.getvalue()
        assert out.getvalue() == ""
