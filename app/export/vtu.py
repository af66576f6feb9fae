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

from fissure.app.export.pieces import velocities
from fissure.app.export.run_folder import RunFolder
from fissure.app.run.tet_file import TET_VTU
from fissure.render.atomic import write_text

SERIES = "fragments.pvd"


def tet_files(run: RunFolder) -> dict:
    """{frame: the run's tet file of it} of the chosen frames that have one."""
    return {k: run.path / TET_VTU.format(k) for k in run.frames if (run.path / TET_VTU.format(k)).is_file()}


def outputs(run: RunFolder) -> list[str]:
    return [f"{f:04d}.vtu" for f in run.frames] + [f"{f:04d}_tets.vtu" for f in tet_files(run)] + [SERIES]


# (meshio writes no mesh without points: a frame without pieces is this, which VTK reads)
EMPTY_VTU = """<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">
  <UnstructuredGrid>
    <Piece NumberOfPoints="0" NumberOfCells="0">
      <Points><DataArray type="Float32" NumberOfComponents="3" format="ascii"></DataArray></Points>
      <Cells>
        <DataArray type="Int32" Name="connectivity" format="ascii"></DataArray>
        <DataArray type="Int32" Name="offsets" format="ascii"></DataArray>
        <DataArray type="UInt8" Name="types" format="ascii"></DataArray>
      </Cells>
    </Piece>
  </UnstructuredGrid>
</VTKFile>
"""


def write(run: RunFolder, stage: Path, each_frame) -> None:
    import meshio

    entries = []
    tets = tet_files(run)
    for k, frame in run.each():
        name = f"{k:04d}.vtu"
        if len(frame.faces):
            meshio.write(stage / name, _surface(frame), file_format="vtu")
        else:
            write_text(stage / name, EMPTY_VTU)
        entries.append(f'    <DataSet timestep="{frame.time!r}" part="0" file={quoteattr(name)}/>')
        if k in tets:
            shutil.copyfile(tets[k], stage / f"{k:04d}_tets.vtu")
            entries.append(f'    <DataSet timestep="{frame.time!r}" part="1" file="{k:04d}_tets.vtu"/>')
        each_frame()
    write_text(stage / SERIES, "\n".join(['<?xml version="1.0"?>',
                                          '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
                                          "  <Collection>", *entries, "  </Collection>", "</VTKFile>", ""]))


def _surface(frame):
    import meshio

    return meshio.Mesh(
        frame.positions, [("triangle", frame.faces)],
        point_data={"velocity": velocities(frame), "rest": frame.rest, "fragment": frame.fragment},
        cell_data={"crack": [frame.face_crack.astype(np.int32)], "material": [frame.face_material.astype(np.int32)],
                   "fragment": [frame.face_fragment]})
