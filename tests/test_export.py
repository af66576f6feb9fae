"""`fissure export`: every format read back (trimesh, meshio, pxr) and checked against the fragment
files: counts, pieces, attributes, velocities of a known motion, time samples; bad input is one
line and exit status 2 with nothing written. The run folder is made by hand: three frames of a
cube moving rigidly, which splits into two pieces (with crack faces) at frame 2."""
import json
import struct
import sys
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest
import trimesh

from fissure.app.cli.main import main
from fissure.app.run.render_settings import save
from fissure.render.atomic import write_json
from fissure.render.camera import Camera, Light
from fissure.render.fragfile import FragmentFrame, read_fragments, write_fragments
from fissure.render.looks import Look
from fissure.render.style import Style

FPS = 20.0
DRIFT = np.array([0.5, -0.25, 1.0])  # m/s, every vertex
SPIN = np.array([0.0, 3.0, 0.0])  # rad/s about the cube's centre
COLOURS = (((0.9, 0.1, 0.1), (0.1, 0.9, 0.1)), ((0.2, 0.3, 0.4), (0.5, 0.6, 0.7)))


def _cube(lo, hi):
    """A closed box: 8 vertices, 12 outward triangles."""
    x = np.array([[lo[0], lo[1], lo[2]], [hi[0], lo[1], lo[2]], [hi[0], hi[1], lo[2]], [lo[0], hi[1], lo[2]],
                  [lo[0], lo[1], hi[2]], [hi[0], lo[1], hi[2]], [hi[0], hi[1], hi[2]], [lo[0], hi[1], hi[2]]])
    f = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                  [2, 3, 7], [2, 7, 6], [1, 2, 6], [1, 6, 5], [3, 0, 4], [3, 4, 7]])
    return x, f


def make_frame(k: int) -> FragmentFrame:
    """Frame k: one cube of material 0, or from frame 2 on two half cubes (the second of material 1),
    each with its two faces at the cut flagged as crack faces; moving rigidly."""
    if k < 2:
        rest, faces = _cube((0, 0, 0), (1, 1, 1))
        fragment, crack, material = np.zeros(8), np.zeros(12), np.zeros(12)
    else:
        a, fa = _cube((0, 0, 0), (0.5, 1, 1))
        b, fb = _cube((0.5, 0, 0), (1, 1, 1))
        rest, faces = np.concatenate([a, b]), np.concatenate([fa, fb + 8])
        fragment = np.repeat([0, 3], 8)  # a piece keeps its id; the new one has another
        crack = np.zeros(24)
        crack[[8, 9, 20, 21]] = 1  # a's +x side, b's -x side
        material = np.repeat([0, 1], 12)
    t = k / FPS
    centre = np.array([0.5, 0.5, 0.5])
    angle = SPIN[1] * t
    c, s = np.cos(angle), np.sin(angle)
    turn = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    positions = (rest - centre) @ turn.T + centre + DRIFT * t
    velocities = DRIFT + np.cross(SPIN, positions - (centre + DRIFT * t))
    return FragmentFrame(positions, rest, fragment, faces, crack, material, frame=k, time=t, velocities=velocities)


@pytest.fixture
def run_dir(tmp_path):
    """A run folder as `fissure run` leaves it: fragment files, render.json, summary.json."""
    run = tmp_path / "run"
    for k in range(3):
        write_fragments(run / "fragments" / f"{k:04d}.ply", make_frame(k))
    style = Style(material_colors=COLOURS, looks=(Look(), Look("gold")))
    save(run, Camera(position=(2, 2, 3), target=(0.5, 0.5, 0.5)), Light(), style, (64, 48),
         materials=["clay", "gold leaf"])
    write_json(run / "summary.json", {"scene": "cube", "fps": FPS, "status": "complete"})
    return run


def export(*args):
    return main(["export", *map(str, args), "--quiet"])


def test_obj_has_a_group_per_piece_and_a_material_per_side(run_dir):
    assert export(run_dir, "--format", "obj") == 0
    out = run_dir / "exports" / "obj"
    assert sorted(p.name for p in out.iterdir()) == ["0000.obj", "0001.obj", "0002.obj", "materials.mtl"]
    text = (out / "0002.obj").read_text()
    assert "mtllib materials.mtl" in text
    groups, current = {}, None
    for line in text.splitlines():
        if line.startswith("g "):
            piece = line[2:]
        elif line.startswith("usemtl "):
            current = (piece, line[7:])
            groups[current] = 0
        elif line.startswith("f "):
            groups[current] += 1
    assert groups == {("piece_0", "clay"): 10, ("piece_0", "clay_interior"): 2,
                      ("piece_3", "gold_leaf"): 10, ("piece_3", "gold_leaf_interior"): 2}
    frame = read_fragments(run_dir / "fragments" / "0002.ply")
    points = np.array([line.split()[1:] for line in text.splitlines() if line.startswith("v ")], float)
    assert np.array_equal(np.sort(points.astype(np.float32), axis=0), np.sort(frame.positions, axis=0))  # exactly
    mesh = trimesh.load(out / "0002.obj", force="mesh", process=False)  # (trimesh splits the groups)
    assert len(mesh.faces) == len(frame.faces)
    library = (out / "materials.mtl").read_text()
    assert "newmtl clay\nKa 0 0 0\nKd 0.9 0.1 0.1" in library  # a plain look: the material's colours
    assert "newmtl clay_interior\nKa 0 0 0\nKd 0.1 0.9 0.1" in library
    assert "newmtl gold_leaf_interior\nKa 0 0 0\nKd 1 0.66 0.2\nKs 1 0.66 0.2" in library  # the gold look's


def _read_glb(path):
    data = path.read_bytes()
    magic, version, length = struct.unpack_from("<III", data)
    assert (magic, version, length) == (0x46546C67, 2, len(data))
    n = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + n])
    binary = data[20 + n + 8:]

    def accessor(i):
        a = doc["accessors"][i]
        view = doc["bufferViews"][a["bufferView"]]
        dtype = "<f4" if a["componentType"] == 5126 else "<u4"
        values = np.frombuffer(binary, dtype, count=view["byteLength"] // 4, offset=view["byteOffset"])
        return values.reshape(-1, 3) if a["type"] == "VEC3" else values

    return doc, accessor


def test_glb_has_a_node_per_piece_and_a_primitive_per_material_and_side(run_dir):
    assert export(run_dir, "--format", "glb") == 0
    path = run_dir / "exports" / "glb" / "0002.glb"
    doc, accessor = _read_glb(path)
    assert [n["name"] for n in doc["nodes"]] == ["piece_0", "piece_3"]
    assert [m["name"] for m in doc["materials"]] == ["clay", "clay_interior", "gold_leaf", "gold_leaf_interior"]
    assert doc["materials"][2]["pbrMetallicRoughness"]["metallicFactor"] == 1.0  # the gold look
    assert doc["materials"][1]["pbrMetallicRoughness"]["baseColorFactor"] == [0.1, 0.9, 0.1, 1.0]
    frame = read_fragments(run_dir / "fragments" / "0002.ply")
    for node, fid in zip(doc["nodes"], (0, 3)):
        primitives = doc["meshes"][node["mesh"]]["primitives"]
        assert [p["material"] for p in primitives] == ([0, 1] if fid == 0 else [2, 3])
        assert [len(accessor(p["indices"])) // 3 for p in primitives] == [10, 2]
        attributes = primitives[0]["attributes"]
        points, v = accessor(attributes["POSITION"]), accessor(attributes["_VELOCITY"])
        mine = frame.fragment == fid
        assert len(points) == mine.sum()
        assert np.array_equal(np.sort(points, axis=0), np.sort(frame.positions[mine], axis=0))
        centre = np.array([0.5, 0.5, 0.5]) + DRIFT * frame.time
        assert np.allclose(v, DRIFT + np.cross(SPIN, points - centre), atol=1e-5)  # the known rigid motion
    scene = trimesh.load(path)
    assert sum(len(g.faces) for g in scene.geometry.values()) == len(frame.faces)


def test_vtu_frames_and_their_pvd_series(run_dir):
    assert export(run_dir, "--format", "vtu", "--frames", "1:") == 0
    out = run_dir / "exports" / "vtu"
    series = ET.parse(out / "fragments.pvd").getroot().find("Collection")
    entries = [(float(d.get("timestep")), d.get("file")) for d in series]
    assert entries == [(1 / FPS, "0001.vtu"), (2 / FPS, "0002.vtu")] and not (out / "0000.vtu").exists()
    for _time, name in entries:
        frame = read_fragments(run_dir / "fragments" / name.replace(".vtu", ".ply"))
        mesh = meshio.read(out / name)
        assert np.array_equal(mesh.points, frame.positions) and np.array_equal(mesh.cells_dict["triangle"], frame.faces)
        assert np.array_equal(mesh.point_data["velocity"], frame.velocities)
        assert np.array_equal(mesh.point_data["rest"], frame.rest)
        assert np.array_equal(mesh.point_data["fragment"], frame.fragment)
        assert np.array_equal(mesh.cell_data["crack"][0], frame.face_crack)
        assert np.array_equal(mesh.cell_data["material"][0], frame.face_material)


def test_usd_stage_samples_every_frame_and_pieces_appear_when_they_break_off(run_dir):
    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom, UsdShade

    assert export(run_dir, "--format", "usd") == 0
    stage = Usd.Stage.Open(str(run_dir / "exports" / "fragments.usdc"))
    assert stage.GetTimeCodesPerSecond() == FPS and (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, 2)
    assert UsdGeom.GetStageUpAxis(stage) == "Y" and stage.GetDefaultPrim().GetName() == "fissure"
    pieces = {p.GetName(): UsdGeom.Mesh(p) for p in stage.GetPrimAtPath("/fissure/pieces").GetChildren()}
    assert sorted(pieces) == ["piece_0", "piece_3"]
    first, second = pieces["piece_0"], pieces["piece_3"]
    assert first.GetPointsAttr().GetTimeSamples() == [0.0, 1.0, 2.0]
    assert len(second.GetPointsAttr().Get(0)) == 0 and len(second.GetPointsAttr().Get(1)) == 0  # not yet there
    for k in range(3):
        frame = read_fragments(run_dir / "fragments" / f"{k:04d}.ply")
        for fid, mesh in ((0, first), (3, second)):
            mine = frame.fragment == fid
            points = np.array(mesh.GetPointsAttr().Get(k))
            assert len(points) == mine.sum() and len(mesh.GetFaceVertexIndicesAttr().Get(k)) == 3 * (
                frame.face_fragment == fid).sum()
            if not mine.any():
                continue
            assert np.array_equal(np.sort(points, axis=0), np.sort(frame.positions[mine], axis=0))
            centre = np.array([0.5, 0.5, 0.5]) + DRIFT * frame.time
            v = np.array(mesh.GetVelocitiesAttr().Get(k))
            assert np.allclose(v, DRIFT + np.cross(SPIN, points - centre), atol=1e-5)
            api = UsdGeom.PrimvarsAPI(mesh)
            assert len(api.GetPrimvar("rest").Get(k)) == len(points)
            assert list(api.GetPrimvar("crack").Get(k)) == ([0] * 12 if k < 2 else [0] * 10 + [1] * 2)
    assert list(UsdGeom.PrimvarsAPI(second).GetPrimvar("materialId").Get(2)) == [1] * 12
    subsets = {s.GetPrim().GetName(): s for s in UsdGeom.Subset.GetAllGeomSubsets(first)}
    assert sorted(subsets) == ["material_0", "material_0_interior"]
    assert list(subsets["material_0_interior"].GetIndicesAttr().Get(1)) == []
    assert list(subsets["material_0_interior"].GetIndicesAttr().Get(2)) == [10, 11]
    bound = UsdShade.MaterialBindingAPI(subsets["material_0_interior"].GetPrim()).ComputeBoundMaterial()[0]
    assert bound.GetPath() == "/fissure/Looks/clay_interior"
    shader = UsdShade.Shader(stage.GetPrimAtPath("/fissure/Looks/clay_interior/PreviewSurface"))
    assert tuple(shader.GetInput("diffuseColor").Get()) == pytest.approx((0.1, 0.9, 0.1))


def test_usd_without_pxr_is_one_line_and_exit_2(run_dir, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pxr", None)  # import pxr raises ImportError
    assert export(run_dir, "--format", "usd") == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "fissure[usd]" in err and "install" in err
    assert not (run_dir / "exports").exists()


@pytest.mark.parametrize("fmt", ["obj", "glb", "vtu", "usd"])
def test_the_same_run_exports_byte_for_byte_the_same(run_dir, tmp_path, fmt):
    if fmt == "usd":
        pytest.importorskip("pxr")
    name = "x.usdc" if fmt == "usd" else "x"
    outs = [tmp_path / "a" / name, tmp_path / "b" / name]
    for out in outs:
        assert export(run_dir, "--format", fmt, "--out", out) == 0
    files = [sorted(p.rglob("*")) if p.is_dir() else [p] for p in outs]
    assert [p.name for p in files[0]] == [p.name for p in files[1]]
    assert all(a.read_bytes() == b.read_bytes() for a, b in zip(*files))


def test_fragment_files_of_version_3_export_with_zero_velocity(run_dir):
    from test_render_fragfile import _version_3

    (run_dir / "fragments" / "0001.ply").write_bytes(_version_3(make_frame(1)))
    assert export(run_dir, "--format", "vtu", "--frames", "1") == 0
    mesh = meshio.read(run_dir / "exports" / "vtu" / "0001.vtu")
    assert len(mesh.points) == 8 and not mesh.point_data["velocity"].any()


def test_a_run_without_summary_takes_its_frame_rate_from_the_frame_times(run_dir):
    from fissure.app.export.run_folder import open_run

    (run_dir / "summary.json").unlink()
    assert open_run(run_dir).fps == pytest.approx(FPS)


@pytest.mark.parametrize("args, expect", [
    (["{missing}", "--format", "obj"], "no such folder"),
    (["{empty}", "--format", "obj"], "not a run folder"),
    (["{run}", "--format", "fbx"], "--format fbx: unknown format, expected one of obj, glb, vtu, usd"),
    (["{run}", "--format", "obj", "--frames", "2-5"], "--frames 2-5: expected A:B"),
    (["{run}", "--format", "obj", "--frames", "3:1"], "must be after the start"),
    (["{run}", "--format", "obj", "--frames", "7:9"], "selects none of the run's frames (the run has frames 0..2)"),
    (["{run}", "--format", "usd", "--out", "{tmp}/stage.abc"], "expected a name ending in .usd, .usda, .usdc"),
    (["{run}", "--format", "obj", "--out", "{run}/summary.json"], "is a file, expected a folder"),
    (["{run}", "--format", "obj"], "required"),  # (no --format: the parser's line)
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(run_dir, tmp_path, capsys, args, expect):
    (tmp_path / "empty").mkdir()
    fill = {"missing": tmp_path / "nope", "empty": tmp_path / "empty", "run": run_dir, "tmp": tmp_path}
    args = [a.format(**fill) for a in args]
    if expect == "required":
        args = args[:1]
    before = sorted(p for p in tmp_path.rglob("*"))
    assert main(["export", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fissure: error: ") and err.count("\n") == 1 and expect in err, err
    assert sorted(p for p in tmp_path.rglob("*")) == before


def test_an_earlier_export_is_replaced_only_with_force(run_dir, capsys):
    assert export(run_dir, "--format", "obj") == 0
    first = (run_dir / "exports" / "obj" / "0002.obj").read_bytes()
    (run_dir / "exports" / "obj" / "notes.txt").write_text("mine")
    assert export(run_dir, "--format", "obj", "--frames", "2") == 2
    err = capsys.readouterr().err
    assert "holds an earlier export" in err and "--force replaces" in err
    write_fragments(run_dir / "fragments" / "0002.ply", make_frame(1))  # the run changed
    assert export(run_dir, "--format", "obj", "--frames", "2", "--force") == 0
    out = run_dir / "exports" / "obj"
    assert (out / "0002.obj").read_bytes() != first and (out / "notes.txt").read_text() == "mine"
    assert not [p for p in run_dir.rglob(".*")]  # no staging folder left


def test_a_bad_fragment_file_names_itself_and_leaves_nothing(run_dir, capsys):
    (run_dir / "fragments" / "0001.ply").write_bytes(b"ply\nnonsense")
    assert export(run_dir, "--format", "glb") == 2
    err = capsys.readouterr().err
    assert "0001.ply" in err and err.count("\n") == 1
    assert not (run_dir / "exports").exists() and not [p for p in run_dir.rglob(".*")]


def test_the_tets_a_run_wrote_are_the_second_part_of_their_frames(run_dir):
    """A run with `--export vtu` writes tets/NNNN.vtu (tests/test_cli_run.py checks their fields);
    the export copies each beside its frame's surface and lists it as part 1."""
    tet = meshio.Mesh(np.eye(4, 3), [("tetra", np.array([[0, 1, 2, 3]]))], cell_data={"damage": [np.array([0.5])]})
    (run_dir / "tets").mkdir()
    meshio.write(run_dir / "tets" / "0001.vtu", tet)
    assert export(run_dir, "--format", "vtu") == 0
    out = run_dir / "exports" / "vtu"
    parts = [(d.get("part"), d.get("file")) for d in ET.parse(out / "fragments.pvd").getroot().find("Collection")]
    assert parts == [("0", "0000.vtu"), ("0", "0001.vtu"), ("1", "0001_tets.vtu"), ("0", "0002.vtu")]
    assert (out / "0001_tets.vtu").read_bytes() == (run_dir / "tets" / "0001.vtu").read_bytes()


@pytest.mark.parametrize("fmt", ["obj", "glb", "vtu", "usd"])
def test_a_frame_without_pieces_exports_as_an_empty_frame(run_dir, fmt):
    if fmt == "usd":
        pytest.importorskip("pxr")
    empty = FragmentFrame(np.zeros((0, 3)), np.zeros((0, 3)), [], np.zeros((0, 3)), frame=3, time=3 / FPS)
    write_fragments(run_dir / "fragments" / "0003.ply", empty)
    assert export(run_dir, "--format", fmt, "--frames", "2:") == 0
    out = run_dir / "exports"
    if fmt == "glb":
        assert len(trimesh.load(out / "glb" / "0003.glb").geometry) == 0
    elif fmt == "vtu":  # (meshio reads no empty mesh)
        piece = ET.parse(out / "vtu" / "0003.vtu").getroot().find("UnstructuredGrid/Piece")
        assert (piece.get("NumberOfPoints"), piece.get("NumberOfCells")) == ("0", "0")
    elif fmt == "obj":
        assert "\nf " not in (out / "obj" / "0003.obj").read_text()
    else:
        from pxr import Usd, UsdGeom

        stage = Usd.Stage.Open(str(out / "fragments.usdc"))
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/fissure/pieces/piece_3"))
        assert len(mesh.GetPointsAttr().Get(2)) == 8 and len(mesh.GetPointsAttr().Get(3)) == 0
