"""`fissure run` and `fissure render` end to end on a small bar: outputs, determinism, re-render,
and bad input (exit 2, one line, no traceback, nothing written)."""
import json
import shutil

import numpy as np
import pytest
from helpers import ROOT, interruptible, run_fissure

pytestmark = pytest.mark.xdist_group("test_cli_run")  # its module fixtures are built in one worker

TINY = ROOT / "tests" / "data" / "tiny.toml"
TINY_MATERIALS = ROOT / "tests" / "data" / "tiny_materials.toml"
# the bars are 2 cells thick: the one warning a --quiet run of them prints (docs/physics.md#locking)
LOCKING_WARNING = "fissure: warning: objects[0] (bar): 2.0 cells through its thinnest part (0.1 m, at ("
SUMMARY_KEYS = {"scene", "seed", "arch", "n_vertices", "n_tets", "n_edges", "frames", "dt", "substeps_per_frame",
                "broken_edges", "fragments", "wall_s", "s_per_frame", "per_frame"}


@pytest.fixture(scope="module")
def tiny_runs(tmp_path_factory):
    """Two runs with the scene's seed (the second in a fresh process, the first in the worker's
    CLI host after other runs: the same bytes from another process and from reused device
    buffers), one with another seed, and the scene of two materials (fibres, plastic core; the
    slow tier runs it again with one thread)."""
    base = tmp_path_factory.mktemp("runs")
    outs = {}
    for name, scene, extra in (("a", TINY, []), ("b", TINY, []), ("other", TINY, ["--seed", "11"]),
                               ("mat_a", TINY_MATERIALS, [])):
        outs[name] = base / name
        done = run_fissure("run", scene, "--out", outs[name], "--quiet", *extra, fresh=name == "b")
        assert done.returncode == 0, done.stderr
        assert done.stdout == "" and all(line.startswith(LOCKING_WARNING) for line in done.stderr.splitlines())
    return outs


PROP = """
[[props]]
name = "stand"
shape = "box"
size = [0.1, 0.2, 0.3]
center = [0.0, -0.1, 0.0]
rotation = [0.0, 90.0, 0.0]
"""


def test_a_run_draws_its_clamps_or_its_props_and_neither_takes_part(tiny_runs, tmp_path):
    """The tiny bar draws a clamp per constraint in its colliders' files; with `clamps = false` and
    a prop it draws the prop only, where the scene puts it; the simulation is the same."""
    from fissure.render.fragfile import read_fragments

    clamps = read_fragments(tiny_runs["a"] / "colliders" / "0001.ply")
    assert sorted(set(clamps.fragment.tolist())) == [0, 1] and len(clamps.faces) == 2 * 12  # hinge, grip
    scene = tmp_path / "props.toml"
    scene.write_text(TINY.read_text().replace("[camera]", PROP + "\n[camera]") + "clamps = false\n")
    out = tmp_path / "props"
    done = run_fissure("run", scene, "--out", out, "--quiet")
    assert done.returncode == 0, done.stderr
    frame = read_fragments(out / "colliders" / "0001.ply")
    assert set(frame.fragment.tolist()) == {0} and len(frame.faces) == 12
    stand = frame.positions.astype(np.float64)
    assert np.allclose(stand.min(axis=0), [-0.15, -0.2, -0.05], atol=1e-6)  # turned 90 degrees about y
    assert np.allclose(stand.max(axis=0), [0.15, 0.0, 0.05], atol=1e-6)
    drawn, plain = (json.loads((d / "summary.json").read_text()) for d in (out, tiny_runs["a"]))
    assert drawn["broken_edges"] == plain["broken_edges"]
    assert drawn["newton_iters"] == plain["newton_iters"] and drawn["cg_iters"] == plain["cg_iters"]


def test_run_writes_frames_fragments_and_summary(tiny_runs):
    out = tiny_runs["a"]
    assert sorted(p.name for p in (out / "frames").iterdir()) == ["0000.png", "0001.png", "0002.png"]
    assert sorted(p.name for p in (out / "fragments").iterdir()) == ["0000.ply", "0001.ply", "0002.ply"]
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= summary.keys()
    assert summary["status"] == "complete" and summary["frames"] == 3 and summary["substeps_per_frame"] == 8
    assert [f["frame"] for f in summary["per_frame"]] == [0, 1, 2]
    assert summary["per_frame"][-1]["broken_edges"] == summary["broken_edges"] > 0
    assert summary["fragments"] >= 2  # the bar breaks in three frames
    from fissure.render.fragfile import read_fragments

    last = read_fragments(out / "fragments" / "0002.ply")
    assert last.n_fragments == summary["fragments"] and last.face_crack.any()
    assert not list(out.rglob(".*part*")), "temporary files left behind"


def test_every_frame_record_breaks_its_time_into_phases(tiny_runs):
    """Each frame's phases (sim.phases), `other` included, add up to its simulation and render
    time; the frames that step spend time assembling, in PCG, line search and fracture."""
    summary = json.loads((tiny_runs["a"] / "summary.json").read_text())
    for record in summary["per_frame"]:
        phases = {k: v for k, v in record["phases_s"].items() if k != "spans"}
        assert all(v >= 0 for v in phases.values())
        assert sum(phases.values()) == pytest.approx(record["sim_s"] + record["render_s"], rel=0.02, abs=2e-3)
        assert phases["render"] > 0
        if record["frame"] > 0:
            assert {"assembly", "pcg", "line_search", "fracture"} <= phases.keys()


def test_a_run_records_its_constraints_forces_energies_and_momenta_per_frame_and_in_curves_csv(tiny_runs):
    """Each frame's record holds the hinge's and the grip's reactions and the grip's displacement
    (velocity x time); curves.csv has a row per frame with the same numbers. The bar is whole at
    rest: nothing pulls (frame 0), then the grip pulls it towards +x and the hinge holds it back."""
    import csv

    summary = json.loads((tiny_runs["a"] / "summary.json").read_text())
    records = summary["per_frame"]
    for record in records:
        assert [c["name"] for c in record["constraints"]] == ["hinge", "grip"]
        assert set(record["energy"]) == {"kinetic", "elastic", "gravity", "work", "dissipated"}
        assert set(record["momentum"]) == {"linear", "angular"}
        grip = record["constraints"][1]
        assert grip["displacement"] == pytest.approx([0.5 * record["time"], 0.2 * record["time"], 0.0], abs=1e-9)
    rest, pulled = records[0], records[1]
    assert rest["energy"]["kinetic"] == 0.0 and rest["energy"]["elastic"] == pytest.approx(0.0, abs=1e-9)
    assert pulled["constraints"][1]["force"][0] > 0.0 > pulled["constraints"][0]["force"][0]
    with open(tiny_runs["a"] / "curves.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["frame"]) for r in rows] == [r["frame"] for r in records]
    for row, record in zip(rows, records):
        assert float(row["grip_fx"]) == record["constraints"][1]["force"][0]
        assert float(row["hinge_my"]) == record["constraints"][0]["moment"][1]
        assert float(row["energy_elastic"]) == record["energy"]["elastic"]
        assert float(row["grip_work"]) == record["constraints"][1]["work"] >= 0.0
        assert float(row["momentum_linear_y"]) == record["momentum"]["linear"][1]


def test_same_seed_gives_identical_bytes_and_another_seed_does_not(tiny_runs):
    """(the slab bar with the same seed twice; the two-material bar with one thread against all
    is in the slow tier)"""
    a, b, other = tiny_runs["a"], tiny_runs["b"], tiny_runs["other"]
    for sub in ("fragments/0002.ply", "frames/0002.png", "fragments/0000.ply"):
        assert (a / sub).read_bytes() == (b / sub).read_bytes(), sub
    assert (a / "fragments/0002.ply").read_bytes() != (other / "fragments/0002.ply").read_bytes()
    # the two-material bar: fibres, direction-dependent strength, plastic flow
    ma = tiny_runs["mat_a"]
    summary = json.loads((ma / "summary.json").read_text())
    assert summary["broken_edges"] > 0 and summary["per_frame"][-1]["plastic_tets"] > 0
    from fissure.render.fragfile import read_fragments

    assert set(read_fragments(ma / "fragments" / "0002.ply").face_material.tolist()) == {0, 1}


@pytest.mark.slow  # 20-30 s: one thread compiles every kernel again
def test_one_thread_gives_the_bytes_of_all_threads(tiny_runs, tmp_path):
    """The two-material bar (fibres, direction-dependent strength, plastic flow) with one thread
    against all: a thread count is part of Taichi's kernel-cache key, so every kernel is compiled
    afresh and one comparison covers every kernel's reductions."""
    out = tmp_path / "one_thread"
    done = run_fissure("run", TINY_MATERIALS, "--out", out, "--quiet", "--threads", "1")
    assert done.returncode == 0, done.stderr
    for sub in ("fragments/0002.ply", "frames/0002.png"):
        assert (out / sub).read_bytes() == (tiny_runs["mat_a"] / sub).read_bytes(), sub


def test_a_run_whose_steps_miss_the_newton_tolerance_says_so_and_names_the_frames(tmp_path):
    """One Newton iteration a solve (split down to an eighth of dt) cannot meet a tight
    tolerance: every step ends above it, the summary counts them and the run's last line says so."""
    scene = tmp_path / "tiny_one_newton.toml"
    scene.write_text(TINY.read_text() + "\n[solver]\nnewton_max_iters = 1\nnewton_tol = 1e-9\n")
    done = run_fissure("run", scene, "--out", tmp_path / "out", "--frames", "2")
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["unconverged_steps"] == summary["steps"] == 8  # frame 1's 8 steps
    last = done.stderr.strip().splitlines()[-1]
    assert last == ("tiny_one_newton: warning: 8 of 8 steps ended above the Newton tolerance (frames 1; "
                    "more [solver] newton_max_iters or a smaller dt helps)")


def test_render_rerenders_the_same_frames_and_takes_a_new_size(tiny_runs, tmp_path):
    run_dir = tmp_path / "copy"
    shutil.copytree(tiny_runs["a"], run_dir)
    for png in (run_dir / "frames").iterdir():
        png.unlink()
    done = run_fissure("render", run_dir, "--quiet")
    assert done.returncode == 0, done.stderr
    for name in ("0000.png", "0002.png"):
        assert (run_dir / "frames" / name).read_bytes() == (tiny_runs["a"] / "frames" / name).read_bytes()
    done = run_fissure("render", run_dir, "--res", "32x24", "--quiet")
    assert done.returncode == 0, done.stderr
    from fissure.render.imageio import read_png

    assert read_png(run_dir / "frames" / "0001.png").shape == (24, 32, 3)
    before = {p.name: p.read_bytes() for p in (run_dir / "frames").iterdir()}
    (run_dir / "fragments" / "0002.ply").write_bytes(b"ply\nformat ascii 1.0\nbroken")
    done = run_fissure("render", run_dir, "--res", "64x48", "--quiet")
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "(no frame was replaced)" in done.stderr
    assert {p.name: p.read_bytes() for p in (run_dir / "frames").iterdir()} == before  # not a mixed set


def test_render_takes_each_frame_where_the_recorded_camera_path_has_the_camera(tiny_runs, tmp_path):
    """A camera path in render.json (as `[camera] path` records it): frame 0 (t = 0, before the
    path moves) is drawn as before, the later frames from the moved eye; the record reads back."""
    from fissure.app.run.render_settings import load

    run_dir = tmp_path / "copy"
    shutil.copytree(tiny_runs["a"], run_dir)
    record = json.loads((run_dir / "render.json").read_text())
    record["camera"]["path"] = [[0.0, 0.0, 0.0, 0.0], [1e-3, 0.0, 0.5, 0.5]]
    (run_dir / "render.json").write_text(json.dumps(record))
    assert load(run_dir)[0].path == ((0.0, 0.0, 0.0, 0.0), (1e-3, 0.0, 0.5, 0.5))
    done = run_fissure("render", run_dir, "--quiet")
    assert done.returncode == 0, done.stderr
    same = {name: (run_dir / "frames" / name).read_bytes() == (tiny_runs["a"] / "frames" / name).read_bytes()
            for name in ("0000.png", "0002.png")}
    assert same == {"0000.png": True, "0002.png": False}


def _video_frames(path):
    """(frames read back, width, height, fps) of an MP4."""
    import cv2

    video = cv2.VideoCapture(str(path))
    size = (int(video.get(cv2.CAP_PROP_FRAME_WIDTH)), int(video.get(cv2.CAP_PROP_FRAME_HEIGHT)))
    fps = video.get(cv2.CAP_PROP_FPS)
    frames = []
    while True:
        ok, frame = video.read()
        if not ok:
            break
        frames.append(frame)
    video.release()
    return frames, size, fps


def test_run_and_render_write_the_frames_as_a_video(tiny_runs, tmp_path):
    """`render --video` re-renders and writes DIR/video.mp4: a frame per frame at the scene's 25
    fps, padded to even sides (33x25 -> 34x26); `run --video` writes its own; a frame of another
    size stops the video in one line and leaves none."""
    from fissure.app.errors import UserError
    from fissure.app.run.video import write_video
    from fissure.render.imageio import read_png, write_png

    run_dir = tmp_path / "copy"
    shutil.copytree(tiny_runs["a"], run_dir)
    done = run_fissure("render", run_dir, "--res", "33x25", "--video", "--quiet")
    assert done.returncode == 0, done.stderr
    frames, size, fps = _video_frames(run_dir / "video.mp4")
    assert len(frames) == 3 and size == (34, 26) and fps == 25.0
    shade = read_png(run_dir / "frames" / "0002.png").astype(float).mean()
    assert abs(frames[2][:25, :33].astype(float).mean() - shade) < 8.0  # the frame, not a blank
    out = tmp_path / "run"
    done = run_fissure("run", TINY, "--out", out, "--frames", "2", "--quiet", "--video")
    assert done.returncode == 0, done.stderr
    frames, size, _fps = _video_frames(out / "video.mp4")
    assert len(frames) == 2 and size == (64, 48)
    write_png(out / "frames" / "0001.png", np.zeros((10, 12, 3), np.uint8))
    (out / "video.mp4").unlink()
    with pytest.raises(UserError, match=r"0001.png: 12x10, expected the first frame's 64x48 \(no video was written\)"):
        write_video(out, 25.0)
    assert sorted(p.name for p in out.iterdir() if "video" in p.name) == []


def test_render_into_another_folder_with_another_camera_leaves_the_run_as_it_was(tiny_runs, tmp_path):
    """`render DIR --out DIR2 --camera ...`: DIR2/frames gets the frames seen from the camera asked
    for (the scene's own camera given as flags: the run's bytes; another eye: other frames), DIR's
    frames are untouched; a second render into DIR2 needs --force; a bad camera item is one line
    naming it."""
    run_dir = tiny_runs["a"]
    before = {p.name: p.read_bytes() for p in (run_dir / "frames").iterdir()}
    other = tmp_path / "other"
    done = run_fissure("render", run_dir, "--out", other, "--camera", "eye=1.5,1.8,3.0", "target=0,0.15,0", "--quiet")
    assert done.returncode == 0, done.stderr
    assert {p.name: p.read_bytes() for p in (run_dir / "frames").iterdir()} == before
    assert (other / "frames" / "0002.png").read_bytes() != before["0002.png"]
    done = run_fissure("render", run_dir, "--out", other, "--quiet")
    assert done.returncode == 2 and done.stderr == f"fissure: error: --out {other}: holds frames already; --force replaces them\n"
    # tests/data/tiny.toml's [camera], given as flags
    done = run_fissure("render", run_dir, "--out", other, "--force", "--quiet", "--camera", "position=0.5,0.6,1.0",
                       "target=0.0,0.15,0.0", "fov=40")
    assert done.returncode == 0, done.stderr
    assert {p.name: p.read_bytes() for p in (other / "frames").iterdir()} == before
    for item, problem in (("fov=500", "must be in (1, 179)"), ("zoom=2", "expected KEY=VALUE with KEY one of position, target, up, fov"),
                          ("eye=1,2", "expected a list of 3 numbers"),
                          ("path=0,1,2,3", "path is a list of keyframes: set it in the scene's [camera] table")):
        done = run_fissure("render", run_dir, "--out", other, "--force", "--quiet", "--camera", item)
        assert done.returncode == 2 and done.stderr.startswith(f"fissure: error: --camera {item}: "), done.stderr
        assert problem in done.stderr and done.stderr.count("\n") == 1, done.stderr


def _bad_scene(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


def _degenerate_mesh_scene(tmp_path):
    import meshio

    X = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0]], dtype=float) * 0.1
    meshio.write(tmp_path / "flat.vtu", meshio.Mesh(X, [("tetra", np.array([[0, 1, 2, 3], [0, 1, 2, 4]]))]))
    text = TINY.read_text().replace('size = [0.4, 0.1, 0.1]\ncenter = [0.0, 0.2, 0.0]\ncell_size = 0.05',
                                    'mesh = "flat.vtu"')
    return _bad_scene(tmp_path, text)


def _mesh_file_scene(tmp_path, name, data):
    (tmp_path / name).write_bytes(data)
    text = TINY.read_text().replace('size = [0.4, 0.1, 0.1]\ncenter = [0.0, 0.2, 0.0]\ncell_size = 0.05',
                                    f'mesh = "{name}"')
    return _bad_scene(tmp_path, text)


@pytest.mark.parametrize("make, expect", [
    (lambda p: _bad_scene(p, "[scene\nfps = 2"), "invalid TOML"),
    (lambda p: _mesh_file_scene(p, "empty.vtu", b""), "empty.vtu: cannot read mesh"),
    (lambda p: _mesh_file_scene(p, "junk.vtu", b"\x00garbage" * 50), "junk.vtu: cannot read mesh"),
    (lambda p: _bad_scene(p, TINY.read_text().replace("E = 1e6", "E = 1e6\nyoungs = 3")), "unknown key"),
    (lambda p: _bad_scene(p, TINY.read_text().replace("nu = 0.3", "nu = 0.5")), "nu = 0.5: must be in (-1, 0.5)"),
    (lambda p: p / "missing.toml", "no such scene file"),
    (lambda p: p / ("x" * 300 + ".toml"), "not a usable file name (File name too long)"),
    (lambda p: _bad_scene(p, "[scene]\na = " + "[" * 100_000 + "]" * 100_000), "nested too deeply to read"),
    (_degenerate_mesh_scene, "(near-)zero volume"),
    (lambda p: _bad_scene(p, TINY.read_text().replace("region_max = [-0.19, 0.3, 0.1]", "region_max = [-0.29, 0.3, 0.1]")),
     "contains no mesh node"),
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, make, expect):
    scene = make(tmp_path)
    out = tmp_path / "out"
    done = run_fissure("run", scene, "--out", out)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and expect in lines[0], done.stderr
    assert "Traceback" not in done.stderr
    assert not out.exists()


@pytest.mark.parametrize("args, expect", [
    (["--res", "64by48"], "--res 64by48: expected WxH"),
    (["--frames", "0"], "frames"),
    (["--arch", "tpu"], "--arch tpu"),
    (["--bogus"], "unrecognized arguments"),
    (["--checkpoint-every", "-1"], "--checkpoint-every -1: expected an integer >= 0"),
    (["--out", "y" * 300], "not a usable folder name (File name too long)"),
    (["--export", "fbx"], "--format fbx: unknown format, expected one of obj, glb, vtu, usd"),
])
def test_bad_flags_are_one_line_exit_2(tmp_path, args, expect):
    done = run_fissure("run", TINY, "--out", tmp_path / "out", *args)
    assert done.returncode == 2 and expect in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("signame, status, code", [("SIGINT", "interrupted", 130), ("SIGTERM", "terminated", 143)])
def test_interrupted_run_leaves_only_complete_files_and_says_how_far_it_got(tmp_path, signame, status, code):
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "fissure.app", "run", str(TINY), "--out", str(out), "--frames", "200"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=interruptible)
    deadline = time.time() + 240
    while not (out / "frames" / "0002.png").exists():
        assert proc.poll() is None and time.time() < deadline, "the run did not get going"
        time.sleep(0.05)
    proc.send_signal(getattr(signal, signame))
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == code
    assert (f"{status} during frame" in stderr or f"{status} while writing the checkpoint after frame" in stderr)
    assert "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == status and summary["frames_written"] >= 3
    assert f"; frames 0..{summary['frames_written'] - 1} are in {out}" in stderr  # wherever the signal landed
    written = sorted(p.name for p in (out / "frames").iterdir())
    assert written == [f"{i:04d}.png" for i in range(summary["frames_written"])]
    assert len(list((out / "fragments").iterdir())) == summary["frames_written"]


def test_a_blow_up_exits_1_keeps_finished_frames_and_records_the_failure(tmp_path, monkeypatch, capsys):
    from fissure.app.cli.main import main
    from fissure.sim.errors import BlowUp
    from fissure.sim.world import World

    real_step = World.step

    def failing_step(self):
        if self.step_index >= 10:
            raise BlowUp(f"step {self.step_index} (t = {self.time:.4f} s): node speed inf m/s exceeds 1000 m/s")
        return real_step(self)

    monkeypatch.setattr(World, "step", failing_step)
    out = tmp_path / "out"
    status = main(["run", str(TINY), "--out", str(out), "--precision", "f64", "--quiet"])
    err = capsys.readouterr().err
    assert status == 1
    assert err.startswith(LOCKING_WARNING) and err.count("\n") == 2  # the bar is 2 cells thick
    failed = err.splitlines()[1]
    assert failed.startswith("fissure: run failed: step 10 (t = 0.0500 s)") and "frames 0..1" in failed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["frames_written"] == 2
    assert sorted(p.name for p in (out / "frames").iterdir()) == ["0000.png", "0001.png"]


def test_a_run_folder_exports_what_its_fragment_files_hold(tiny_runs, tmp_path):
    """The run of two materials, in every format: the pieces, faces and velocities of its last
    frame; and `run --export vtu` writes the same once the run is complete, with each frame's tets
    and their fields beside the surface."""
    import meshio
    import trimesh

    from fissure.app.cli.main import main
    from fissure.render.fragfile import read_fragments

    run = tiny_runs["mat_a"]
    last = read_fragments(run / "fragments" / "0002.ply")
    names = [f"piece_{i}" for i in np.unique(last.fragment)]
    assert last.velocities is not None and np.abs(last.velocities).max() > 0
    for fmt in ("obj", "glb", "vtu"):
        assert main(["export", str(run), "--format", fmt, "--out", str(tmp_path / fmt), "--quiet"]) == 0
    text = (tmp_path / "obj" / "0002.obj").read_text()
    assert [line[2:] for line in text.splitlines() if line.startswith("g ")] == names
    assert text.count("\nf ") == len(last.faces) and text.count("\nv ") == len(last.positions)
    scene = trimesh.load(tmp_path / "glb" / "0002.glb")
    assert sorted(scene.graph.nodes_geometry) and sum(len(g.faces) for g in scene.geometry.values()) == len(last.faces)
    mesh = meshio.read(tmp_path / "vtu" / "0002.vtu")
    assert np.array_equal(mesh.point_data["velocity"], last.velocities)
    assert np.array_equal(mesh.cell_data["material"][0], last.face_material) and len(set(last.face_material)) == 2
    try:
        from pxr import Usd, UsdGeom
    except ImportError:  # (the usd extra: tests/test_export.py reads a stage back where it is installed)
        Usd = None
    if Usd is not None:
        assert main(["export", str(run), "--format", "usd", "--out", str(tmp_path / "run.usda"), "--quiet"]) == 0
        stage = Usd.Stage.Open(str(tmp_path / "run.usda"))
        prims = {p.GetName(): UsdGeom.Mesh(p) for p in stage.GetPrimAtPath("/fissure/pieces").GetChildren()}
        assert sorted(prims) == sorted(names)  # every piece of any frame (here the last has them all)
        faces = sum(len(m.GetFaceVertexCountsAttr().Get(2)) for m in prims.values())
        assert faces == len(last.faces) and stage.GetTimeCodesPerSecond() == 25.0
    out = tmp_path / "run"
    done = run_fissure("run", TINY_MATERIALS, "--out", out, "--quiet", "--export", "vtu")
    assert done.returncode == 0 and done.stderr.startswith(LOCKING_WARNING) and done.stderr.count("\n") == 1
    assert (out / "exports" / "vtu" / "0002.vtu").read_bytes() == (tmp_path / "vtu" / "0002.vtu").read_bytes()
    assert sorted(p.name for p in (out / "tets").iterdir()) == ["0000.vtu", "0001.vtu", "0002.vtu"]
    series = (out / "exports" / "vtu" / "fragments.pvd").read_text()
    assert series.count('part="1"') == 3 and 'file="0002_tets.vtu"' in series
    tets = meshio.read(out / "exports" / "vtu" / "0002_tets.vtu")
    summary = json.loads((out / "summary.json").read_text())
    assert len(tets.cells_dict["tetra"]) == summary["n_tets"] and len(tets.points) == summary["n_nodes_final"]
    cells = {k: v[0] for k, v in tets.cell_data.items()}
    assert cells["fragment"].max() + 1 == summary["per_frame"][2]["fragments"]
    assert set(np.unique(cells["material"])) == {0, 1} and cells["fibre"].shape == (summary["n_tets"], 3)
    assert 0 < cells["damage"].max() <= 1 and cells["degradation"].min() >= 0 and cells["degradation"].max() <= 1
    assert (cells["damage"] > 0).sum() >= 1 and (cells["plastic_flow"] >= 0).all()
    assert (cells["plastic_strain"] >= 0).all()
    assert tets.point_data["velocity"].shape == tets.points.shape
    stress = cells["stress"].reshape(-1, 3, 3)
    assert np.allclose(stress, stress.transpose(0, 2, 1), rtol=1e-4, atol=1e-3 * np.abs(stress).max())  # (Cauchy)
    assert np.abs(stress).max() > 0 and (cells["von_mises"] >= 0).all()


def test_a_run_with_a_collider_writes_and_draws_it(tiny_runs, tmp_path):
    """A ball pressed onto the tiny bar: colliders/NNNN.ply holds it where the summary says,
    the frames show it, and `fissure render` draws it again the same."""
    from fissure.render.fragfile import read_fragments
    from fissure.render.imageio import read_png

    scene = tmp_path / "ball.toml"
    scene.write_text(TINY.read_text() + """
[[colliders]]
name = "ball"
shape = "sphere"
size = [0.05, 0.0, 0.0]
keyframes = [[0.0, 0.0, 0.4, 0.0], [0.08, 0.0, 0.27, 0.0]]
""")
    out, plain = tmp_path / "ball", tiny_runs["a"]  # the same bar without the ball
    done = run_fissure("run", scene, "--out", out, "--quiet")
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["colliders"] == [{"name": "ball", "shape": "sphere", "size": [0.05, 0.0, 0.0], "rotation": [0.0, 0.0, 0.0]}]
    for f in summary["per_frame"]:
        shapes = read_fragments(out / "colliders" / f"{f['frame']:04d}.ply")
        ball = shapes.positions[shapes.fragment == 0]  # (the constraints' clamps come after it)
        centre = np.array(f["collider_centers"][0])
        assert np.allclose(np.linalg.norm(ball - centre, axis=1), 0.05, atol=1e-6)
        assert set(shapes.fragment.tolist()) == {0, 1, 2}
    assert summary["per_frame"][-1]["collider_centers"] == [[0.0, 0.27, 0.0]]
    with_ball = read_png(out / "frames" / "0000.png").astype(int)
    assert np.abs(with_ball - read_png(plain / "frames" / "0000.png").astype(int)).max() > 50  # it is drawn
    first = (out / "frames" / "0002.png").read_bytes()
    (out / "frames" / "0002.png").unlink()
    done = run_fissure("render", out, "--quiet")
    assert done.returncode == 0, done.stderr
    assert (out / "frames" / "0002.png").read_bytes() == first


def test_version_threads_and_a_users_kernel_cache(tmp_path):
    from fissure.app.runtime import cpu_cores

    done = run_fissure("--version")
    assert done.returncode == 0 and done.stdout.startswith("fissure ") and done.stdout.count("\n") == 1
    # more threads than cores only slow a run down: capped, and said so in one line
    done = run_fissure("run", TINY, "--out", tmp_path / "t", "--frames", "1", "--quiet", "--threads", "9999",
                       env={"TI_OFFLINE_CACHE_FILE_PATH": str(tmp_path / "cache"), "FISSURE_CACHE_DIR": ""})
    assert done.returncode == 0, done.stderr
    note, warning = done.stderr.splitlines()
    assert note == f"fissure: --threads 9999: this machine has {cpu_cores()} cores; using {cpu_cores()}"
    assert warning.startswith(LOCKING_WARNING)
    assert json.loads((tmp_path / "t" / "summary.json").read_text())["threads"] == cpu_cores()
    assert any((tmp_path / "cache").iterdir())  # the user's cache folder is used, without a warning


def test_frame_files_past_9999_are_found_and_replaced(tmp_path):
    from fissure.app.run.outputs import Target, numbered, replace_earlier_run

    (tmp_path / "frames").mkdir()
    for name in ("0007.png", "9999.png", "10000.png", "notes.png", "123.png"):
        (tmp_path / "frames" / name).write_bytes(b"")
    assert [p.name for p in numbered(tmp_path / "frames", ".png")] == ["0007.png", "9999.png", "10000.png"]
    new = tmp_path / ".fissure-next"
    (new / "frames").mkdir(parents=True)
    (new / "frames" / "0000.png").write_bytes(b"new")
    replace_earlier_run(Target(tmp_path, new))
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == ["0000.png", "123.png", "notes.png"]
    assert not new.exists()


def test_output_folder_problems_are_one_line_and_leftover_temporaries_are_cleaned(tmp_path):
    in_the_way = tmp_path / "afile"
    in_the_way.write_text("mine")
    for out in (in_the_way, in_the_way / "below"):
        done = run_fissure("run", TINY, "--out", out, "--quiet")
        assert done.returncode == 2 and "Traceback" not in done.stderr
        assert done.stderr == f"fissure: error: --out {out}: {in_the_way} is a file, expected a folder\n"
    assert in_the_way.read_text() == "mine"
    out = tmp_path / "run"
    (out / "fragments").mkdir(parents=True)
    stale = [out / "fragments" / ".0003.part1234.ply", out / ".summary.part99.json"]
    mine = out / "fragments" / ".notes.part1.ply"
    for p in stale + [mine]:
        p.write_bytes(b"")
    done = run_fissure("run", TINY, "--out", out, "--quiet", "--frames", "1")
    assert done.returncode == 0, done.stderr
    assert not any(p.exists() for p in stale) and mine.exists()  # a killed run's temporaries, not the user's


def test_a_mesh_with_inverted_tets_is_run_with_a_warning(tmp_path):
    import meshio

    X = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], float) * 0.1
    T = np.array([[0, 2, 1, 3], [1, 2, 3, 4]])  # the first is inverted
    meshio.write(tmp_path / "two.msh", meshio.Mesh(X, [("tetra", T)]), file_format="gmsh22", binary=False)
    scene = tmp_path / "two.toml"
    scene.write_text(TINY.read_text().replace("size = [0.4, 0.1, 0.1]", 'mesh = "two.msh"')
                     .replace("cell_size = 0.05\n", "").split("[[constraints]]")[0])
    done = run_fissure("run", scene, "--out", tmp_path / "o", "--quiet", "--frames", "1")
    assert done.returncode == 0, done.stderr
    assert done.stderr == f"fissure: warning: {tmp_path / 'two.msh'}: 1 inverted tets re-oriented\n"


def test_runs_too_big_for_the_machine_are_refused_up_front(tmp_path):
    huge = tmp_path / "huge.toml"
    huge.write_text(TINY.read_text().replace("cell_size = 0.05", "cell_size = 0.0001"))
    from fissure.sim.model.mesh import box_bcc, box_bcc_tet_count

    done = run_fissure("check", huge)
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    tets = box_bcc_tet_count((0.4, 0.1, 0.1), 0.0001)  # 4.8e10
    assert "a run needs about" in done.stderr and f"about {tets:.3g} tets" in done.stderr and "free" in done.stderr
    out = tmp_path / "out"
    for args in (("run", huge, "--out", out), ("run", TINY, "--out", out, "--res", "40000x40000"),
                 ("run", TINY, "--out", out, "--max-memory", "10M")):
        done = run_fissure(*args, "--quiet")
        assert done.returncode == 2 and "a run needs about" in done.stderr and "Traceback" not in done.stderr, done.stderr
    assert not out.exists()  # nothing written
    done = run_fissure("check", TINY, "--max-memory", "lots")
    assert done.stderr == "fissure: error: --max-memory lots: expected a size such as 8G, 512M or a number of bytes\n"

    for size, cell in (((0.4, 0.1, 0.1), 0.05), ((1.0, 0.125, 0.5), 0.0625), ((0.3, 0.2, 0.1), 0.037)):
        assert box_bcc_tet_count(size, cell) == box_bcc(size, (0, 0, 0), cell).n_tets


def test_a_run_that_will_take_more_than_an_hour_says_so_once_it_knows():
    from fissure.app.run.progress import long_run_warning

    assert long_run_warning([50.0], 1000) is None  # one frame (with the compiles) is not a rate yet
    assert long_run_warning([50.0, 5.0], 700) is None  # 58 min
    assert long_run_warning([50.0, 5.0], 800) == ("fissure: warning: at 5 s a frame the 800 frames left take about "
                                                  "1.1 h (Ctrl-C stops it and keeps what is written)")


def test_a_run_whose_steps_are_slow_warns_within_its_first_frame_and_only_once():
    """(a dt of 5e-12 s makes 8e9 steps a frame: two frames would never come)"""
    from fissure.app.run.progress import LongRunWatch

    watch = LongRunWatch()
    assert watch.step(0.01, 8_000_000_000) is None and watch.step(0.02, 8_000_000_000) is None
    assert watch.step(0.01, 7_999_999_997) == ("fissure: warning: at 0.01 s a step the 7,999,999,997 steps left "
                                               "take about 2.2e+04 h (Ctrl-C stops it and keeps what is written)")
    assert watch.step(0.01, 7_999_999_996) is None and watch.frame([50.0, 5.0], 800) is None  # said once
    quick = LongRunWatch()
    assert [quick.step(0.01, 1000) for _ in range(5)] == [None] * 5  # 10 s left
    assert quick.frame([50.0, 5.0], 800).startswith("fissure: warning: at 5 s a frame the 800 frames left")
