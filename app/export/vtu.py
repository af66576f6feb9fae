"""VTU per frame and a PVD time series, for ParaView: NNNN.vtu holds the frame's surface triangles
(the fragment files' surface) with point data `velocity`, `rest` and `fragment` and cell data
`crack`, `material` and `fragment`; fragments.pvd lists the frames at their times. The run writes
no tets, so the tets' own fields (damage, degradation, plastic state, fibre) are not in it."""
from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from app.export.pieces import velocities
from app.export.run_folder import RunFolder
from render.atomic import write_text

SERIES = "fragments.pvd"


def outputs(frames: list[int]) -> list[str]:
    return [f"{f:04d}.vtu" for f in frames] + [SERIES]


def write(run: RunFolder, stage: Path, each_frame) -> None:
    import meshio

    entries = []
    for k, frame in run.each():
        name = f"{k:04d}.vtu"
        mesh = meshio.Mesh(
            frame.positions, [("triangle", frame.faces)],
            point_data={"velocity": velocities(frame), "rest": frame.rest, "fragment": frame.fragment},
            cell_data={"crack": [frame.face_crack.astype(np.int32)], "material": [frame.face_material.astype(np.int32)],
                       "fragment": [frame.face_fragment]})
        meshio.write(stage / name, mesh, file_format="vtu")
        entries.append(f'    <DataSet timestep="{frame.time!r}" part="0" file={quoteattr(name)}/>')
        each_frame()
    write_text(stage / SERIES, "\n".join(['<?xml version="1.0"?>',
                                          '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
                                          "  <Collection>", *entries, "  </Collection>", "</VTKFile>", ""]))
