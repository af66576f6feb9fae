"""Fragment files: one binary little-endian PLY per frame holding every fragment of that frame.
This is the only thing render reads from a simulation, so the reader is strict: anything that is
not exactly the format below raises FrameFileError naming the file and the problem.

    ply
    format binary_little_endian 1.0
    comment fissure frame <frame> time <t seconds>
    element vertex N
    property float x / y / z          current position
    property float rx / ry / rz       rest position (solid texturing)
    property int fragment             fragment id, 0..F-1
    property uchar crack              1: the vertex belongs to crack faces (interior colour)
    property ushort material          material id (the material's position in the scene file)
    element face K
    property list uchar int vertex_indices
    end_header

Triangles are counter-clockwise seen from outside. A vertex is all-crack or all-surface, and of
one material (writers duplicate vertices on the rim of a crack and where materials meet), so a
triangle's kind and material are its vertices'. Files of the first version, without `material`,
are read as material 0.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from render.atomic import write_bytes
from render.errors import FrameFileError

VERTEX_DTYPE = np.dtype(
    [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rx", "<f4"), ("ry", "<f4"), ("rz", "<f4"),
     ("fragment", "<i4"), ("crack", "u1"), ("material", "<u2")]
)
VERTEX_DTYPE_V1 = np.dtype([(name, VERTEX_DTYPE[name]) for name in VERTEX_DTYPE.names if name != "material"])
FACE_DTYPE = np.dtype([("count", "u1"), ("vertex_indices", "<i4", (3,))])
_PLY_TYPES = {"<f4": "float", "<i4": "int", "|u1": "uchar", "<u2": "ushort"}


def _properties(dtype) -> list[str]:
    return [f"property {_PLY_TYPES[dtype[name].str]} {name}" for name in dtype.names]


_VERTEX_PROPERTIES = _properties(VERTEX_DTYPE)
_LAYOUTS = {len(_VERTEX_PROPERTIES): VERTEX_DTYPE, len(_VERTEX_PROPERTIES) - 1: VERTEX_DTYPE_V1}
_FACE_PROPERTY = "property list uchar int vertex_indices"
_COMMENT = re.compile(r"comment fissure frame (-?\d+) time (\S+)")


@dataclass
class FragmentFrame:
    positions: np.ndarray  # f32[N,3] current positions
    rest: np.ndarray  # f32[N,3] rest positions
    fragment: np.ndarray  # i32[N] fragment id per vertex
    crack: np.ndarray  # u8[N] 1 = crack-face vertex
    faces: np.ndarray  # i32[K,3] counter-clockwise seen from outside
    frame: int = 0
    time: float = 0.0
    material: np.ndarray | None = None  # u16[N] material id per vertex (None: all 0)

    def __post_init__(self):
        self.positions = _as_array(self.positions, np.float32, (-1, 3), "positions")
        self.rest = _as_array(self.rest, np.float32, (-1, 3), "rest")
        self.fragment = _as_array(self.fragment, np.int32, (-1,), "fragment")
        self.crack = _as_array(self.crack, np.uint8, (-1,), "crack")
        self.faces = _as_array(self.faces, np.int32, (-1, 3), "faces")
        n_vertices = len(self.positions)
        material = np.zeros(n_vertices) if self.material is None else self.material
        if np.any(np.asarray(material) < 0) or np.any(np.asarray(material) > 65535):
            raise ValueError("FragmentFrame.material: ids must be in 0..65535")
        self.material = _as_array(material, np.uint16, (-1,), "material")
        self.frame = int(self.frame)
        self.time = float(self.time)
        n = len(self.positions)
        if not len(self.rest) == len(self.fragment) == len(self.crack) == len(self.material) == n:
            raise ValueError(
                f"FragmentFrame: {n} positions but {len(self.rest)} rest, {len(self.fragment)} fragment, "
                f"{len(self.crack)} crack, {len(self.material)} material entries")

    @property
    def n_fragments(self) -> int:
        return int(self.fragment.max()) + 1 if len(self.fragment) else 0


def _as_array(value, dtype, shape, name) -> np.ndarray:
    arr = np.ascontiguousarray(value, dtype=dtype)
    if arr.size == 0:
        return arr.reshape(tuple(0 if s == -1 else s for s in shape))
    if arr.ndim != len(shape) or (len(shape) == 2 and arr.shape[1] != shape[1]):
        raise ValueError(f"FragmentFrame.{name}: shape {arr.shape}, expected {shape} (-1 = any)")
    return arr


def frame_problem(frame: FragmentFrame) -> str | None:
    """The first thing that makes `frame` not a valid fragment frame, or None."""
    n = len(frame.positions)
    for name in ("positions", "rest"):
        bad = np.flatnonzero(~np.isfinite(getattr(frame, name)).all(axis=1))
        if len(bad):
            return f"vertex {bad[0]} has a non-finite {name[:-1] if name == 'positions' else name} value"
    if n and frame.fragment.min() < 0:
        return f"vertex {int(np.argmin(frame.fragment))} has fragment id {frame.fragment.min()}, expected >= 0"
    if n and frame.crack.max() > 1:
        return f"vertex {int(np.argmax(frame.crack))} has crack = {frame.crack.max()}, expected 0 or 1"
    if len(frame.faces):
        lo, hi = int(frame.faces.min()), int(frame.faces.max())
        if lo < 0 or hi >= n:
            face = int(np.flatnonzero(((frame.faces < 0) | (frame.faces >= n)).any(axis=1))[0])
            return f"face {face} has vertex index {lo if lo < 0 else hi} out of range 0..{n - 1}"
    return None


def encode_fragments(frame: FragmentFrame) -> bytes:
    problem = frame_problem(frame)
    if problem:
        raise ValueError(f"FragmentFrame (frame {frame.frame}): {problem}")
    n, k = len(frame.positions), len(frame.faces)
    header = "\n".join(
        ["ply", "format binary_little_endian 1.0",
         f"comment fissure frame {frame.frame} time {frame.time!r}",
         f"element vertex {n}", *_VERTEX_PROPERTIES,
         f"element face {k}", _FACE_PROPERTY, "end_header", ""])
    vertices = np.empty(n, VERTEX_DTYPE)
    for i, axis in enumerate("xyz"):
        vertices[axis] = frame.positions[:, i]
        vertices["r" + axis] = frame.rest[:, i]
    vertices["fragment"] = frame.fragment
    vertices["crack"] = frame.crack
    vertices["material"] = frame.material
    faces = np.empty(k, FACE_DTYPE)
    faces["count"] = 3
    faces["vertex_indices"] = frame.faces
    return header.encode("ascii") + vertices.tobytes() + faces.tobytes()


def write_fragments(path, frame: FragmentFrame) -> None:
    """Write `frame` to `path` atomically (temporary name, then rename)."""
    write_bytes(path, encode_fragments(frame))


def read_fragments(path) -> FragmentFrame:
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise FrameFileError(path, f"cannot read ({err.strerror or err})") from None
    return decode_fragments(data, path)


def decode_fragments(data: bytes, path="<bytes>") -> FragmentFrame:
    frame_no, time, n, k, dtype, body = _parse_header(data, path)
    vbytes = n * dtype.itemsize
    if len(body) < vbytes:
        raise FrameFileError(path, f"truncated: {len(body)} bytes after the header, {n} vertices need {vbytes}")
    vertices = np.frombuffer(body, dtype, count=n)
    face_bytes = body[vbytes:]
    whole = min(k, len(face_bytes) // FACE_DTYPE.itemsize)
    faces = np.frombuffer(face_bytes, FACE_DTYPE, count=whole)
    not_triangles = np.flatnonzero(faces["count"] != 3)
    if len(not_triangles):
        i = int(not_triangles[0])
        raise FrameFileError(path, f"face {i} has {faces['count'][i]} vertices, expected triangles (3)")
    expected = k * FACE_DTYPE.itemsize
    if len(face_bytes) != expected:
        what = "truncated" if len(face_bytes) < expected else "trailing data"
        raise FrameFileError(path, f"{what}: {len(face_bytes)} bytes of faces, {k} triangles need {expected}")
    frame = FragmentFrame(
        positions=np.stack([vertices[a] for a in "xyz"], axis=1),
        rest=np.stack([vertices["r" + a] for a in "xyz"], axis=1),
        fragment=vertices["fragment"], crack=vertices["crack"],
        faces=faces["vertex_indices"].reshape(-1, 3), frame=frame_no, time=time,
        material=vertices["material"] if "material" in dtype.names else None)
    problem = frame_problem(frame)
    if problem:
        raise FrameFileError(path, problem)
    return frame


def _parse_header(data: bytes, path):
    """-> (frame, time, n_vertices, n_faces, vertex dtype, bytes after the header)."""
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply\n") or end < 0:
        raise FrameFileError(path, "not a PLY file (expected 'ply' ... 'end_header')")
    try:
        lines = data[:end].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise FrameFileError(path, "header is not ASCII") from None
    comments = [line for line in lines if line.startswith("comment")]
    lines = [line.strip() for line in lines[1:] if not line.startswith("comment")]
    if not lines or lines[0] != "format binary_little_endian 1.0":
        got = lines[0] if lines else "nothing"
        raise FrameFileError(path, f"format line is '{got}', expected 'format binary_little_endian 1.0'")
    n = _element_count(lines, 1, "vertex", path)
    count = next((i for i, line in enumerate(lines[2:]) if not line.startswith("property")), len(lines) - 2)
    dtype = _LAYOUTS.get(count, VERTEX_DTYPE)
    want = _properties(dtype)
    layout = lines[2:2 + len(want)]
    if layout != want:
        i = next(i for i, w in enumerate(want) if i >= len(layout) or layout[i] != w)
        got = f"'{layout[i]}'" if i < len(layout) else "end of header"
        raise FrameFileError(path, f"vertex property {i + 1} is {got}, expected '{want[i]}'")
    at = 2 + len(want)
    k = _element_count(lines, at, "face", path)
    if lines[at + 1:] != [_FACE_PROPERTY]:
        raise FrameFileError(path, f"face properties {lines[at + 1:]}, expected ['{_FACE_PROPERTY}']")
    stamp = next((m for m in map(_COMMENT.fullmatch, comments) if m), None)
    if stamp is None:
        raise FrameFileError(path, "no 'comment fissure frame <frame> time <t>' line in the header")
    try:
        time = float(stamp.group(2))
    except ValueError:
        raise FrameFileError(path, f"time = {stamp.group(2)}: expected a number") from None
    return int(stamp.group(1)), time, n, k, dtype, data[end + len(b"end_header\n"):]


def _element_count(lines, at, name, path) -> int:
    parts = lines[at].split() if at < len(lines) else []
    if len(parts) != 3 or parts[:2] != ["element", name] or not parts[2].isdigit():
        got = lines[at] if at < len(lines) else "end of header"
        raise FrameFileError(path, f"header line '{got}', expected 'element {name} <count>'")
    return int(parts[2])
