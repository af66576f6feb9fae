"""The fragment file format: byte-exact round trip, and one-line FrameFileErrors naming the file."""
import numpy as np
import pytest

from fissure.render.errors import FrameFileError
from fissure.render.fragfile import (
    FACE_DTYPE,
    VERTEX_DTYPE,
    FragmentFrame,
    decode_fragments,
    encode_fragments,
    read_fragments,
    write_fragments,
)


def random_frame(rng, n=40, k=60, fragments=3) -> FragmentFrame:
    """Vertices in `fragments` equal blocks; each face joins three vertices of one block."""
    block = n // fragments
    fragment = np.minimum(np.arange(n) // block, fragments - 1)
    which = rng.integers(0, fragments, k)
    faces = which[:, None] * block + rng.integers(0, block, (k, 3))
    return FragmentFrame(
        positions=rng.normal(size=(n, 3)), rest=rng.normal(size=(n, 3)), fragment=fragment, faces=faces,
        face_crack=rng.integers(0, 2, k), face_material=rng.integers(0, 3, k), frame=17, time=17 * 5e-3 / 3,
        velocities=rng.normal(size=(n, 3)))


@pytest.fixture
def frame():
    return random_frame(np.random.default_rng(7))


def test_round_trip_is_byte_exact(tmp_path, frame):
    path = tmp_path / "0017.ply"
    write_fragments(path, frame)
    back = read_fragments(path)
    for name in ("positions", "rest", "velocities", "fragment", "faces", "face_crack", "face_material"):
        got, want = getattr(back, name), getattr(frame, name)
        assert got.dtype == want.dtype and np.array_equal(got, want), name
    assert (back.frame, back.time) == (frame.frame, frame.time)
    again = tmp_path / "again.ply"
    write_fragments(again, back)
    assert again.read_bytes() == path.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["0017.ply", "again.ply"]  # no temporary left behind


VERTEX_BYTES, FACE_BYTES = 47, 13  # 9 floats, int fragment, uint8 crack, uint16 material, int weld; count, 3 ints


def test_layout_is_the_documented_ply(frame):
    data = encode_fragments(frame)
    header, body = data.split(b"end_header\n", 1)
    assert header.startswith(b"ply\nformat binary_little_endian 1.0\ncomment fissure frame 17 time ")
    assert b"\ncomment fissure fragment file version 4\n" in header
    assert header.endswith(b"property float32 vz\nproperty int32 fragment\nproperty uint8 crack\n"
                           b"property uint16 material\nproperty int32 weld\nelement face 60\n"
                           b"property list uint8 int32 vertex_indices\n")
    n = int(header.split(b"element vertex ")[1].split(b"\n")[0])
    assert len(body) == n * VERTEX_BYTES + 60 * FACE_BYTES
    vertices = np.frombuffer(body, VERTEX_DTYPE, count=n)
    faces = np.frombuffer(body[n * VERTEX_BYTES:], FACE_DTYPE)
    assert np.all(faces["count"] == 3)
    corners = faces["vertex_indices"]
    assert np.array_equal(vertices["weld"][corners], frame.faces)  # each copy names its surface vertex
    assert np.array_equal(vertices["vx"], frame.velocities[vertices["weld"], 0])
    for flag, want in (("crack", frame.face_crack), ("material", frame.face_material)):
        assert np.all(vertices[flag][corners] == want[:, None]), flag  # a triangle's three vertices agree
    keys = np.stack([vertices["weld"], vertices["material"], vertices["crack"]], axis=1)
    assert len(np.unique(keys, axis=0)) == n  # one copy per (vertex, material, crack), no more


def test_meshio_and_plyfile_read_the_file(tmp_path, frame):
    import meshio

    plyfile = pytest.importorskip("plyfile")
    path = tmp_path / "0017.ply"
    write_fragments(path, frame)
    mesh = meshio.read(path)
    weld = mesh.point_data["weld"]
    assert np.array_equal(weld[mesh.cells_dict["triangle"]], frame.faces)
    assert np.array_equal(mesh.points.astype(np.float32), frame.positions[weld])
    velocities = np.stack([mesh.point_data[f"v{a}"] for a in "xyz"], axis=1)
    assert np.array_equal(velocities, frame.velocities[weld])
    assert np.array_equal(mesh.point_data["crack"][mesh.cells_dict["triangle"][:, 0]], frame.face_crack)
    ply = plyfile.PlyData.read(str(path))
    vertex = ply["vertex"].data
    assert np.array_equal(vertex["fragment"], frame.fragment[weld])
    assert np.array_equal(np.stack(ply["face"].data["vertex_indices"]), mesh.cells_dict["triangle"])


def _version_3(frame) -> bytes:
    """The frame as the writer of version 3 wrote it: no velocity, the flags on the faces."""
    from fissure.render.fragfile import FACE_DTYPE_V3, VERTEX_DTYPE_V3

    vertices = np.empty(len(frame.positions), VERTEX_DTYPE_V3)
    for i, a in enumerate("xyz"):
        vertices[a], vertices["r" + a] = frame.positions[:, i], frame.rest[:, i]
    vertices["fragment"] = frame.fragment
    faces = np.empty(len(frame.faces), FACE_DTYPE_V3)
    faces["count"], faces["vertex_indices"] = 3, frame.faces
    faces["crack"], faces["material"] = frame.face_crack, frame.face_material
    props = "".join(f"property float {p}\n" for p in ("x", "y", "z", "rx", "ry", "rz")) + "property int fragment\n"
    header = (f"ply\nformat binary_little_endian 1.0\ncomment fissure frame 17 time 0.5\n"
              f"element vertex {len(vertices)}\n{props}element face {len(faces)}\n"
              "property list uchar int vertex_indices\nproperty uchar crack\nproperty ushort material\nend_header\n")
    return header.encode() + vertices.tobytes() + faces.tobytes()


def test_files_of_version_3_read_without_velocities(frame):
    back = decode_fragments(_version_3(frame))
    for name in ("positions", "rest", "fragment", "faces", "face_crack", "face_material"):
        assert np.array_equal(getattr(back, name), getattr(frame, name)), name
    assert back.velocities is None and back.time == 0.5


def _older_version(frame, with_material: bool) -> bytes:
    """The frame as the writers before face properties wrote it: a vertex per (vertex, crack,
    material) of the faces, the flags on the vertices."""
    from fissure.render.fragfile import FACE_DTYPE_V1, VERTEX_DTYPE_V1, VERTEX_DTYPE_V2

    key = (frame.faces * 4 + frame.face_material[:, None]) * 2 + frame.face_crack[:, None]
    uniq, inverse = np.unique(key.reshape(-1), return_inverse=True)
    node = uniq // 8
    dtype = VERTEX_DTYPE_V2 if with_material else VERTEX_DTYPE_V1
    vertices = np.empty(len(uniq), dtype)
    for i, a in enumerate("xyz"):
        vertices[a], vertices["r" + a] = frame.positions[node, i], frame.rest[node, i]
    vertices["fragment"], vertices["crack"] = frame.fragment[node], uniq % 2
    if with_material:
        vertices["material"] = uniq // 2 % 4
    faces = np.empty(len(frame.faces), FACE_DTYPE_V1)
    faces["count"], faces["vertex_indices"] = 3, inverse.reshape(-1, 3)
    props = "".join(f"property {t} {p}\n" for t, p in [("float", a) for a in ("x", "y", "z", "rx", "ry", "rz")]
                    + [("int", "fragment"), ("uchar", "crack")] + ([("ushort", "material")] if with_material else []))
    header = (f"ply\nformat binary_little_endian 1.0\ncomment fissure frame 17 time 0.5\nelement vertex {len(uniq)}\n"
              f"{props}element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
    return header.encode() + vertices.tobytes() + faces.tobytes()


@pytest.mark.parametrize("with_material", [True, False], ids=["version 2", "version 1"])
def test_files_of_earlier_versions_read_with_their_flags_on_the_faces(frame, with_material):
    back = decode_fragments(_older_version(frame, with_material))
    assert np.array_equal(back.positions[back.faces], frame.positions[frame.faces])
    assert np.array_equal(back.face_fragment, frame.face_fragment)
    assert np.array_equal(back.face_crack, frame.face_crack)
    want = frame.face_material if with_material else np.zeros(len(frame.faces))
    assert back.face_material.dtype == np.uint16 and np.array_equal(back.face_material, want)


def test_empty_frame_round_trips(tmp_path):
    empty = FragmentFrame(np.zeros((0, 3)), np.zeros((0, 3)), [], np.zeros((0, 3)), frame=0, time=0.0)
    write_fragments(tmp_path / "e.ply", empty)
    back = read_fragments(tmp_path / "e.ply")
    assert back.positions.shape == (0, 3) and back.faces.shape == (0, 3)


def corrupt(data: bytes, how: str) -> bytes:
    header, body = data.split(b"end_header\n", 1)
    header += b"end_header\n"
    n = int(header.split(b"element vertex ")[1].split(b"\n")[0])
    vertices = np.frombuffer(body, VERTEX_DTYPE, count=n)
    faces_at = n * VERTEX_BYTES
    first_face = np.frombuffer(body[faces_at:], FACE_DTYPE, count=1)[0]["vertex_indices"]
    if how == "truncated":
        return data[:-5]
    if how == "trailing":
        return data + b"\0"
    if how == "ascii":
        return header.replace(b"binary_little_endian", b"ascii") + body
    if how == "big-endian":
        return header.replace(b"binary_little_endian", b"binary_big_endian") + body
    if how == "not-ply":
        return b"solid x\n" + data[4:]
    if how == "missing-property":
        return header.replace(b"property float32 rz\n", b"") + body
    if how == "no-stamp":
        return header.replace(b"comment fissure frame", b"comment other") + body
    if how == "quad":
        return header + body[:faces_at] + b"\x04" + body[faces_at + 1:]
    if how in ("index", "negative-index"):
        last = len(body) - 4  # last index of the last face
        return header + body[:last] + np.int32(n if how == "index" else -1).tobytes()
    if how == "nan":
        return header + np.float32(np.nan).tobytes() + body[4:]
    if how == "crack-flag":
        at = int(first_face[0]) * VERTEX_BYTES + 40  # the crack flag of the first face's first vertex
        return header + body[:at] + b"\x07" + body[at + 1:]
    if how == "mixed-fragments":
        at = faces_at + 1  # the first face's vertex indices: a vertex of fragment 0, two of fragment 2
        zero, two = (int(np.flatnonzero(vertices["fragment"] == f)[0]) for f in (0, 2))
        return header + body[:at] + np.int32([zero, two, two]).tobytes() + body[at + 12:]
    if how == "corner-flags":
        at = int(first_face[1]) * VERTEX_BYTES + 40  # the crack flag of the first face's second vertex
        return header + body[:at] + bytes([1 - body[at]]) + body[at + 1:]
    if how == "weld-gap":
        at = (n - 1) * VERTEX_BYTES + 43  # the last vertex's weld
        return header + body[:at] + np.int32(vertices["weld"].max() + 5).tobytes() + body[at + 4:]
    raise AssertionError(how)


@pytest.mark.parametrize("how, expect", [
    ("truncated", "truncated"), ("trailing", "trailing data"), ("ascii", "format line"),
    ("big-endian", "format line"), ("not-ply", "not a PLY"), ("missing-property", "vertex property 6 is"),
    ("no-stamp", "comment fissure frame"), ("quad", "4 vertices"), ("index", "out of range"),
    ("negative-index", "out of range"), ("nan", "non-finite"), ("crack-flag", "face 0 has crack = 7"),
    ("mixed-fragments", "joins vertices of fragments"), ("weld-gap", "without a gap"),
    ("corner-flags", "has vertices of crack"),
])
def test_malformed_files_name_file_and_problem(tmp_path, frame, how, expect):
    path = tmp_path / f"{how}.ply"
    path.write_bytes(corrupt(encode_fragments(frame), how))
    with pytest.raises(FrameFileError) as err:
        read_fragments(path)
    message = str(err.value)
    assert message.startswith(f"{path}: ") and expect in message and "\n" not in message


def test_missing_file(tmp_path):
    with pytest.raises(FrameFileError, match="nothing.ply: cannot read"):
        read_fragments(tmp_path / "nothing.ply")


def test_writer_refuses_invalid_frames(tmp_path, frame):
    frame.faces[3, 1] = len(frame.positions)
    with pytest.raises(ValueError, match="face 3 has vertex index 40 out of range"):
        write_fragments(tmp_path / "bad.ply", frame)
    assert not list(tmp_path.iterdir())
    with pytest.raises(ValueError, match="positions but"):
        FragmentFrame(np.zeros((3, 3)), np.zeros((2, 3)), [0, 0, 0], [[0, 1, 2]])


def test_fragment_count_is_largest_id_plus_one(frame):
    assert decode_fragments(encode_fragments(frame)).n_fragments == 3
