"""How many tets a tet mesh file holds, before it is read: for the memory estimate (app.run.guards),
which must refuse a file of a million tets before meshio and the run allocate for them.

`.vtu` and legacy `.vtk` files state their cell count in text ahead of the arrays (a `.vtu`'s
`<Piece NumberOfCells="...">`, a `.vtk`'s `CELLS n ...` line, ASCII even in binary files; n counts
the offsets from version 5 of the format, one more than the cells), so the
file is scanned for that in blocks without being parsed: constant memory, and for a `.vtu` it stops
at its appended data. A cell count bounds the tets from above (other cells are dropped later).
Gmsh's `.msh` puts its element count in a binary header in binary files, so it is read with meshio:
its arrays are about 40 bytes a tet, under 1 % of the 5 kB a tet costs a run, so the estimate still
comes before the cost it guards. A file that gives no count counts as 0: reading it properly says
what is wrong with it."""
from __future__ import annotations

import re
from pathlib import Path

from fissure.app.errors import UserError

BLOCK = 1 << 20
_VTU_CELLS = re.compile(rb'NumberOfCells\s*=\s*"(\d+)"')
_VTK_CELLS = re.compile(rb"\nCELLS[ \t]+(\d+)\s")  # (the space after: the whole number)


def _scan(path: Path, pattern: re.Pattern, stop: bytes | None, first_only: bool) -> int:
    """The sum of the counts `pattern` finds in the file (the first, with first_only), read in blocks
    up to `stop`; 0 if it finds none."""
    total, tail = 0, b""
    with open(path, "rb") as f:
        while True:
            block = f.read(BLOCK)
            if not block:
                return total
            text = tail + block
            end = text.find(stop) if stop else -1
            found = [int(m[1]) for m in pattern.finditer(text if end < 0 else text[:end])]
            if found and first_only:
                return found[0]
            total += sum(found)
            if end >= 0:
                return total
            # the next block starts again 64 bytes back, so a count split across two blocks is seen
            # (a count wholly inside those bytes was seen already: matches start past them next time)
            tail = text[-64:]
            last = max((m.end() for m in pattern.finditer(tail)), default=0)
            tail = tail[last:]


def _vtk_cells(path: Path) -> int:
    """The CELLS count; from version 5 of the format it counts the offsets, one more than the cells."""
    with open(path, "rb") as f:
        version = re.match(rb"# vtk DataFile Version (\d+)", f.readline(100))
    count = _scan(path, _VTK_CELLS, None, first_only=True)
    return max(count - 1, 0) if version and int(version[1]) >= 5 else count


def _msh_tets(path: Path) -> int:
    from fissure.sim.model.mesh import read_mesh_file

    if not path.is_file():
        return 0
    return sum(len(c.data) for c in read_mesh_file(path).cells if c.type == "tetra")


def tets_in_file(path: Path, what: str) -> int:
    """About (at most) how many tets the mesh file holds; 0 if it does not say."""
    from fissure.sim.errors import MeshError

    path = Path(path)
    suffix = path.suffix.lower()
    try:
        if suffix == ".vtu":
            return _scan(path, _VTU_CELLS, b"<AppendedData", first_only=False)
        if suffix == ".vtk":
            return _vtk_cells(path)
        return _msh_tets(path)
    except OSError:
        return 0  # (missing or unreadable: the mesh reader names it)
    except MeshError as err:
        raise UserError(f"{what}: {err}") from None
