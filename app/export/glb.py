"""glTF 2.0 binary (GLB) per frame: NNNN.glb with a node and a mesh `piece_<id>` per fragment
(extras: fragment id), the mesh's triangles in one primitive per material and side (outer or
crack faces, the crack faces' primitive using the material `<name>_interior`), over the piece's
own vertices with POSITION and the custom attributes _VELOCITY and _REST (rest position). Every
file lists every material of the run, outer then interior, in material order (metallic for the
metal looks). Written here rather than through trimesh, whose exporter makes a mesh of one
primitive."""
from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

from fissure.app.export.pieces import pieces, velocities
from fissure.app.export.run_folder import RunFolder
from fissure.render.atomic import write_bytes

FLOAT, UINT = 5126, 5125  # glTF component types
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


def outputs(run: RunFolder) -> list[str]:
    return [f"{f:04d}.glb" for f in run.frames]


def write(run: RunFolder, stage: Path, each_frame) -> None:
    for k, frame in run.each():
        write_bytes(stage / f"{k:04d}.glb", encode_frame(run, frame, k))
        each_frame()


def material_index(material: int, crack: int) -> int:
    return 2 * material + crack


def encode_frame(run: RunFolder, frame, number: int) -> bytes:
    blob = _Buffer()
    nodes, meshes = [], []
    v = velocities(frame)
    for piece in pieces(frame):
        attributes = {"POSITION": blob.vec3(frame.positions[piece.vertices], bounds=True),
                      "_VELOCITY": blob.vec3(v[piece.vertices]), "_REST": blob.vec3(frame.rest[piece.vertices])}
        primitives = [{"attributes": attributes, "indices": blob.indices(piece.faces[faces]),
                       "material": material_index(material, crack), "mode": 4}
                      for material, crack, faces in piece.groups()]
        nodes.append({"name": piece.name, "mesh": len(meshes), "extras": {"fragment": piece.fragment}})
        meshes.append({"name": piece.name, "primitives": primitives})
    used = int(frame.face_material.max()) + 1 if len(frame.faces) else 0
    scene = {"name": run.scene, "nodes": list(range(len(nodes)))}
    doc = {"asset": {"version": "2.0", "generator": "fissure"},
           "extras": {"frame": number, "time": frame.time},
           "scene": 0, "scenes": [scene], "nodes": nodes, "meshes": meshes,
           "materials": _materials(run, max(used, len(run.materials))), **blob.json()}
    if not meshes:  # (glTF allows no empty arrays: a frame without pieces is a scene without nodes)
        for key in ("nodes", "meshes", "accessors", "bufferViews", "buffers"):
            doc.pop(key)
        scene.pop("nodes")
    if not doc["materials"]:
        doc.pop("materials")
    return _glb(doc, blob.data())


def _materials(run: RunFolder, count: int) -> list[dict]:
    out = []
    for m in range(count):
        look = run.material(m)
        for crack, colour in ((0, look.surface), (1, look.interior)):
            out.append({"name": f"{look.name}_interior" if crack else look.name,
                        "pbrMetallicRoughness": {"baseColorFactor": [*map(float, colour), 1.0],
                                                 "metallicFactor": 1.0 if look.metallic and not crack else 0.0,
                                                 "roughnessFactor": 0.35 if look.metallic else 0.6}})
    return out


class _Buffer:
    """The binary chunk and the accessors and buffer views into it."""

    def __init__(self):
        self.parts, self.views, self.accessors, self.length = [], [], [], 0

    def _view(self, data: bytes, target: int) -> int:
        self.views.append({"buffer": 0, "byteOffset": self.length, "byteLength": len(data), "target": target})
        pad = -len(data) % 4
        self.parts.append(data + b"\0" * pad)
        self.length += len(data) + pad
        return len(self.views) - 1

    def vec3(self, values: np.ndarray, bounds: bool = False) -> int:
        values = np.ascontiguousarray(values, dtype="<f4")
        accessor = {"bufferView": self._view(values.tobytes(), ARRAY_BUFFER), "componentType": FLOAT,
                    "count": len(values), "type": "VEC3"}
        if bounds:
            accessor["min"], accessor["max"] = values.min(axis=0).tolist(), values.max(axis=0).tolist()
        self.accessors.append(accessor)
        return len(self.accessors) - 1

    def indices(self, faces: np.ndarray) -> int:
        flat = np.ascontiguousarray(faces, dtype="<u4").reshape(-1)
        self.accessors.append({"bufferView": self._view(flat.tobytes(), ELEMENT_ARRAY_BUFFER),
                               "componentType": UINT, "count": len(flat), "type": "SCALAR"})
        return len(self.accessors) - 1

    def data(self) -> bytes:
        return b"".join(self.parts)

    def json(self) -> dict:
        return {"accessors": self.accessors, "bufferViews": self.views, "buffers": [{"byteLength": self.length}]}


def _glb(doc: dict, binary: bytes) -> bytes:
    text = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text
    if binary:
        chunks += struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<III", 0x46546C67, 2, 12 + len(chunks)) + chunks
