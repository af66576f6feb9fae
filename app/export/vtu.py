"""VTU per frame and a PVD time series, for ParaView: NNNN.vtu holds the frame's surface triangles
(the fragment files' surface) with point data `velocity`, `rest` and `fragment` and cell data
`crack`, `material` and `fragment`; where the run wrote the frame's tets (`fissure run --export
vtu`: DIR/tets/NNNN.vtu, app.run.tet_file) they come as NNNN_tets.vtu, the frame's second part.
fragments.pvd lists the frames at their times."""
from __future__ import annotations

import shutil
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from app.export.pieces import velocities
from app.export.run_folder import RunFolder
from app.run.tet_file import TET_VTU
from render.atomic import write_text

SERIES = "fragments.pvd"


def tet_files(run: RunFolder) -> dict:
    """{frame: the run's tet file of it} of the chosen frames that have one."""
    return {k: run.path / TET_VTU.format(k) for k in run.frames if (run.path / TET_VTU.format(k)).is_file()}


def outputs(run: RunFolder) -> list[str]:
    return [f"{f:04d}.vtu" for f in run.frames] + [f"{f:04d}_tets.vtu" for f in tet_files(run)] + [SERIES]


def write(run: RunFolder, stage: Path, each_frame) -> None:
    import meshio

    entries = []
    tets = tet_files(run)
    for k, frame in run.each():
        name = f"{k:04d}.vtu"
        mesh = meshio.Mesh(
            frame.positions, [("triangle", frame.faces)],
            point_data={"velocity": velocities(frame), "rest": frame.rest, "fragment": frame.fragment},
            cell_data={"crack": [frame.face_crack.astype(np.int32)], "material": [frame.face_material.astype(np.int32)],
                       "fragment": [frame.face_fragment]})
        meshio.write(stage / name, mesh, file_format="vtu")
        entries.append(f'    <DataSet timestep="{frame.time!r}" part="0" file={quoteattr(name)}/>')
        if k in tets:
            shutil.copyfile(tets[k], stage / f"{k:04d}_tets.vtu")
            entries.append(f'    <DataSet timestep="{frame.time!r}" part="1" file="{k:04d}_tets.vtu"/>')
        each_frame()
    write_text(stage / SERIES, "\n".join(['<?xml version="1.0"?>',
                                          '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
                                          "  <Collection>", *entries, "  </Collection>", "</VTKFile>", ""]))
