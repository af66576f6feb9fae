"""The fragment file format: byte-exact round trip, and one-line FrameFileErrors naming the file."""
import numpy as np
import pytest

from render.fragfile import (FACE_DTYPE, FragmentFrame, decode_fragments, encode_fragments, read_fragments,
                             write_fragments)
from render.errors import FrameFileError


def random_frame(rng, n=40, k=60, fragments=3) -> FragmentFrame:
    return FragmentFrame(
        positions=rng.normal(size=(n, 3)), rest=rng.normal(size=(n, 3)),
        fragment=rng.integers(0, fragments, n), crack=rng.integers(0, 2, n),
        faces=rng.integers(0, n, (k, 3)), frame=17, time=17 * 5e-3 / 3, material=rng.integers(0, 3, n))


@pytest.fixture
def frame():
    return random_frame(np.random.default_rng(7))


def test_round_trip_is_byte_exact(tmp_path, frame):
    path = tmp_path / "0017.ply"
    write_fragments(path, frame)
    back = read_fragments(path)
    for name in ("positions", "rest", "fragment", "crack", "faces", "material"):
        got, want = getattr(back, name), getattr(frame, name)
        assert got.dtype == want.dtype and np.array_equal(got, want), name
    assert (back.frame, back.time) == (frame.frame, frame.time)
    again = tmp_path / "again.ply"
    write_fragments(again, back)
    assert again.read_bytes() == path.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["0017.ply", "again.ply"]  # no temporary left behind


def test_layout_is_the_documented_ply(frame):
    data = encode_fragments(frame)
    header, body = data.split(b"end_header\n", 1)
    assert header.startswith(b"ply\nformat binary_little_endian 1.0\ncomment fissure frame 17 time ")
    assert b"property list uchar int vertex_indices" in header
    assert b"property ushort material\nelement face" in header
    assert len(body) == 40 * 31 + 60 * 13  # 6 floats, int, uchar, ushort per vertex; uchar + 3 ints per face
    faces = np.frombuffer(body[40 * 31:], FACE_DTYPE)
    assert np.all(faces["count"] == 3) and np.array_equal(faces["vertex_indices"], frame.faces)


def test_files_of_the_first_version_without_material_read_as_material_0(frame):
    from render.fragfile import VERTEX_DTYPE, VERTEX_DTYPE_V1

    header, body = encode_fragments(frame).split(b"end_header\n", 1)
    current = np.frombuffer(body[: 40 * 31], VERTEX_DTYPE)
    v1 = np.empty(40, VERTEX_DTYPE_V1)
    for name in VERTEX_DTYPE_V1.names:
        v1[name] = current[name]
    v1_header = header.replace(b"property ushort material\n", b"") + b"end_header\n"
    back = decode_fragments(v1_header + v1.tobytes() + body[40 * 31:])
    assert np.array_equal(back.positions, frame.positions) and np.array_equal(back.faces, frame.faces)
    assert back.material.dtype == np.uint16 and not back.material.any()


def test_empty_frame_round_trips(tmp_path):
    empty = FragmentFrame(np.zeros((0, 3)), np.zeros((0, 3)), [], [], np.zeros((0, 3)), frame=0, time=0.0)
    write_fragments(tmp_path / "e.ply", empty)
    back = read_fragments(tmp_path / "e.ply")
    assert back.positions.shape == (0, 3) and back.faces.shape == (0, 3)


def corrupt(data: bytes, how: str) -> bytes:
    header, body = data.split(b"end_header\n", 1)
    header += b"end_header\n"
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
        return header.replace(b"property float rz\n", b"") + body
    if how == "no-stamp":
        return header.replace(b"comment fissure", b"comment other") + body
    if how == "quad":
        faces_at = len(body) - 60 * 13
        return header + body[:faces_at] + b"\x04" + body[faces_at + 1:]
    if how == "index":
        last = len(body) - 4  # last index of the last face
        return header + body[:last] + np.int32(40).tobytes()
    if how == "negative-index":
        last = len(body) - 4
        return header + body[:last] + np.int32(-1).tobytes()
    if how == "nan":
        return header + np.float32(np.nan).tobytes() + body[4:]
    if how == "crack-flag":
        return header + body[:28] + b"\x07" + body[29:]
    raise AssertionError(how)


@pytest.mark.parametrize("how, expect", [
    ("truncated", "truncated"), ("trailing", "trailing data"), ("ascii", "format line"),
    ("big-endian", "format line"), ("not-ply", "not a PLY"), ("missing-property", "vertex property 6 is"),
    ("no-stamp", "comment fissure frame"), ("quad", "4 vertices"), ("index", "out of range"),
    ("negative-index", "out of range"), ("nan", "non-finite"), ("crack-flag", "crack = 7"),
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
        FragmentFrame(np.zeros((3, 3)), np.zeros((2, 3)), [0, 0, 0], [0, 0, 0], [[0, 1, 2]])


def test_fragment_count_is_largest_id_plus_one(frame):
    assert decode_fragments(encode_fragments(frame)).n_fragments == 3
