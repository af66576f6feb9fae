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
    element face K
    property list uchar int vertex_indices
    property uchar crack              1: a crack face (interior colour)
    property ushort material          material id (the material's position in the scene file)
    end_header

Triangles are counter-clockwise seen from outside, and a triangle's three vertices belong to one
fragment. Each fragment is a closed surface that shares no vertex with another: the simulation
writes one vertex per node, or the objects' embedded surface (app.run.fragments, docs/cli.md). Files of the earlier versions, with `crack` (version 1)
and `material` (version 2) on the vertices and nothing on the faces, are read too: a triangle
takes its first vertex's crack flag and material (those writers duplicated vertices on the rims
of cracks and where materials meet, so a triangle's vertices agreed).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from render.atomic import write_bytes
from render.errors import FrameFileError

VERTEX_DTYPE = np.dtype(
    [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rx", "<f4"), ("ry", "<f4"), ("rz", "<f4"), ("fragment", "<i4")])
FACE_DTYPE = np.dtype([("count", "u1"), ("vertex_indices", "<i4", (3,)), ("crack", "u1"), ("material", "<u2")])
VERTEX_DTYPE_V2 = np.dtype(VERTEX_DTYPE.descr + [("crack", "u1"), ("material", "<u2")])
VERTEX_DTYPE_V1 = np.dtype(VERTEX_DTYPE.descr + [("crack", "u1")])
FACE_DTYPE_V1 = np.dtype([("count", "u1"), ("vertex_indices", "<i4", (3,))])
_PLY_TYPES = {"<f4": "float", "<i4": "int", "|u1": "uchar", "<u2": "ushort"}
_LIST_PROPERTY = "property list uchar int vertex_indices"


def _properties(dtype) -> list[str]:
    return [f"property {_PLY_TYPES[dtype[name].str]} {name}" for name in dtype.names
            if name not in ("count", "vertex_indices")]


# vertex property count -> (vertex dtype, face dtype, face property lines)
_LAYOUTS = {
    len(VERTEX_DTYPE.names): (VERTEX_DTYPE, FACE_DTYPE, [_LIST_PROPERTY, *_properties(FACE_DTYPE)]),
    len(VERTEX_DTYPE_V2.names): (VERTEX_DTYPE_V2, FACE_DTYPE_V1, [_LIST_PROPERTY]),
    len(VERTEX_DTYPE_V1.names): (VERTEX_DTYPE_V1, FACE_DTYPE_V1, [_LIST_PROPERTY]),
}
_COMMENT = re.compile(r"comment fissure frame (-?\d+) time (\S+)")


@dataclass
class FragmentFrame:
    positions: np.ndarray  # f32[N,3] current positions
    rest: np.ndarray  # f32[N,3] rest positions
    fragment: np.ndarray  # i32[N] fragment id per vertex
    faces: np.ndarray  # i32[K,3] counter-clockwise seen from outside
    face_crack: np.ndarray | None = None  # u8[K] 1 = crack face (None: all 0)
    face_material: np.ndarray | None = None  # u16[K] material id per face (None: all 0)
    frame: int = 0
    time: float = 0.0

    def __post_init__(self):
        self.positions = _as_array(self.positions, np.float32, (-1, 3), "positions")
        self.rest = _as_array(self.rest, np.float32, (-1, 3), "rest")
        self.fragment = _as_array(self.fragment, np.int32, (-1,), "fragment")
        self.faces = _as_array(self.faces, np.int32, (-1, 3), "faces")
        k = len(self.faces)
        crack = np.zeros(k) if self.face_crack is None else self.face_crack
        material = np.zeros(k) if self.face_material is None else self.face_material
        if np.any(np.asarray(material) < 0) or np.any(np.asarray(material) > 65535):
            raise ValueError("FragmentFrame.face_material: ids must be in 0..65535")
        self.face_crack = _as_array(crack, np.uint8, (-1,), "face_crack")
        self.face_material = _as_array(material, np.uint16, (-1,), "face_material")
        self.frame = int(self.frame)
        self.time = float(self.time)
        n = len(self.positions)
        if not len(self.rest) == len(self.fragment) == n or not len(self.face_crack) == len(self.face_material) == k:
            raise ValueError(
                f"FragmentFrame: {n} positions but {len(self.rest)} rest, {len(self.fragment)} fragment entries; "
                f"{k} faces but {len(self.face_crack)} face_crack, {len(self.face_material)} face_material entries")

    @property
    def n_fragments(self) -> int:
        return int(self.fragment.max()) + 1 if len(self.fragment) else 0

    @property
    def face_fragment(self) -> np.ndarray:
        """i32[K] the fragment of each triangle (its vertices')."""
        return self.fragment[self.faces[:, 0]] if len(self.faces) else np.zeros(0, np.int32)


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
    if len(frame.faces):
        lo, hi = int(frame.faces.min()), int(frame.faces.max())
        if lo < 0 or hi >= n:
            face = int(np.flatnonzero(((frame.faces < 0) | (frame.faces >= n)).any(axis=1))[0])
            return f"face {face} has vertex index {lo if lo < 0 else hi} out of range 0..{n - 1}"
        if frame.face_crack.max() > 1:
            face = int(np.argmax(frame.face_crack))
            return f"face {face} has crack = {frame.face_crack.max()}, expected 0 or 1"
        frag = frame.fragment[frame.faces]
        mixed = np.flatnonzero((frag != frag[:, :1]).any(axis=1))
        if len(mixed):
            return f"face {int(mixed[0])} joins vertices of fragments {sorted(set(frag[mixed[0]].tolist()))}, expected one"
    return None


def encode_fragments(frame: FragmentFrame) -> bytes:
    problem = frame_problem(frame)
    if problem:
        raise ValueError(f"FragmentFrame (frame {frame.frame}): {problem}")
    n, k = len(frame.positions), len(frame.faces)
    header = "\n".join(
        ["ply", "format binary_little_endian 1.0",
         f"comment fissure frame {frame.frame} time {frame.time!r}",
         f"element vertex {n}", *_properties(VERTEX_DTYPE),
         f"element face {k}", _LIST_PROPERTY, *_properties(FACE_DTYPE), "end_header", ""])
    vertices = np.empty(n, VERTEX_DTYPE)
    for i, axis in enumerate("xyz"):
        vertices[axis] = frame.positions[:, i]
        vertices["r" + axis] = frame.rest[:, i]
    vertices["fragment"] = frame.fragment
    faces = np.empty(k, FACE_DTYPE)
    faces["count"] = 3
    faces["vertex_indices"] = frame.faces
    faces["crack"] = frame.face_crack
    faces["material"] = frame.face_material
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
    frame_no, time, n, k, vdtype, fdtype, body = _parse_header(data, path)
    vbytes = n * vdtype.itemsize
    if len(body) < vbytes:
        raise FrameFileError(path, f"truncated: {len(body)} bytes after the header, {n} vertices need {vbytes}")
    vertices = np.frombuffer(body, vdtype, count=n)
    face_bytes = body[vbytes:]
    whole = min(k, len(face_bytes) // fdtype.itemsize)
    faces = np.frombuffer(face_bytes, fdtype, count=whole)
    not_triangles = np.flatnonzero(faces["count"] != 3)
    if len(not_triangles):
        i = int(not_triangles[0])
        raise FrameFileError(path, f"face {i} has {faces['count'][i]} vertices, expected triangles (3)")
    expected = k * fdtype.itemsize
    if len(face_bytes) != expected:
        what = "truncated" if len(face_bytes) < expected else "trailing data"
        raise FrameFileError(path, f"{what}: {len(face_bytes)} bytes of faces, {k} triangles need {expected}")
    index = faces["vertex_indices"].reshape(-1, 3)
    if "crack" in fdtype.names:
        crack, material = faces["crack"], faces["material"]
    else:  # earlier versions: on the vertices (a triangle's agree); bad indices are reported below
        first = np.clip(index[:, 0], 0, max(n - 1, 0))
        crack = vertices["crack"][first] if n else np.zeros(len(index), np.uint8)
        material = vertices["material"][first] if n and "material" in vdtype.names else None
    frame = FragmentFrame(
        positions=np.stack([vertices[a] for a in "xyz"], axis=1),
        rest=np.stack([vertices["r" + a] for a in "xyz"], axis=1),
        fragment=vertices["fragment"], faces=index, face_crack=crack, face_material=material,
        frame=frame_no, time=time)
    problem = frame_problem(frame)
    if problem:
        raise FrameFileError(path, problem)
    return frame


def _parse_header(data: bytes, path):
    """-> (frame, time, n_vertices, n_faces, vertex dtype, face dtype, bytes after the header)."""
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
    vdtype, fdtype, face_properties = _LAYOUTS.get(count, _LAYOUTS[len(VERTEX_DTYPE.names)])
    want = _properties(vdtype)
    layout = lines[2:2 + len(want)]
    if layout != want:
        i = next(i for i, w in enumerate(want) if i >= len(layout) or layout[i] != w)
        got = f"'{layout[i]}'" if i < len(layout) else "end of header"
        raise FrameFileError(path, f"vertex property {i + 1} is {got}, expected '{want[i]}'")
    at = 2 + len(want)
    k = _element_count(lines, at, "face", path)
    if lines[at + 1:] != face_properties:
        raise FrameFileError(path, f"face properties {lines[at + 1:]}, expected {face_properties}")
    stamp = next((m for m in map(_COMMENT.fullmatch, comments) if m), None)
    if stamp is None:
        raise FrameFileError(path, "no 'comment fissure frame <frame> time <t>' line in the header")
    try:
        time = float(stamp.group(2))
    except ValueError:
        raise FrameFileError(path, f"time = {stamp.group(2)}: expected a number") from None
    return int(stamp.group(1)), time, n, k, vdtype, fdtype, data[end + len(b"end_header\n"):]


def _element_count(lines, at, name, path) -> int:
    parts = lines[at].split() if at < len(lines) else []
    if len(parts) != 3 or parts[:2] != ["element", name] or not parts[2].isdigit():
        got = lines[at] if at < len(lines) else "end of header"
        raise FrameFileError(path, f"header line '{got}', expected 'element {name} <count>'")
    return int(parts[2])
