"""OBJ per frame: NNNN.obj with an object and group `piece_<id>` per fragment, its faces under
`usemtl <material>` (outer) and `usemtl <material>_interior` (crack faces), and one
`materials.mtl` beside the frames with each material's colours. OBJ has no place for velocities
or rest positions: the other formats carry them."""
from __future__ import annotations

from pathlib import Path

from fissure.app.export.pieces import pieces
from fissure.app.export.run_folder import RunFolder
from fissure.render.atomic import write_text

LIBRARY = "materials.mtl"


def outputs(run: RunFolder) -> list[str]:
    return [f"{f:04d}.obj" for f in run.frames] + [LIBRARY]


def material_name(run: RunFolder, material: int, crack: int) -> str:
    name = run.material(material).name
    return f"{name}_interior" if crack else name


def write(run: RunFolder, stage: Path, each_frame) -> None:
    used = set()
    for k, frame in run.each():
        lines = [f"# fissure frame {k} time {frame.time!r}", f"mtllib {LIBRARY}"]
        first = 1  # OBJ numbers vertices from 1, over the whole file
        for piece in pieces(frame):
            lines += [f"o {piece.name}", f"g {piece.name}"]
            lines.append(_rows("v %.9g %.9g %.9g", frame.positions[piece.vertices]))
            for material, crack, faces in piece.groups():
                used.add((material, crack))
                lines.append(f"usemtl {material_name(run, material, crack)}")
                lines.append(_rows("f %d %d %d", piece.faces[faces] + first))
            first += len(piece.vertices)
        write_text(stage / f"{k:04d}.obj", "\n".join(line for line in lines if line) + "\n")
        each_frame()
    write_text(stage / LIBRARY, _library(run, used))


def _rows(fmt: str, values) -> str:
    """One line of `fmt` per row of `values` (one formatting call for the lot)."""
    if not len(values):
        return ""
    return "\n".join([fmt] * len(values)) % tuple(values.reshape(-1).tolist())


def _library(run: RunFolder, used: set) -> str:
    """Every material of the run, outer and interior, and any other id the frames use."""
    ids = set(range(len(run.materials))) | {m for m, _crack in used}
    blocks = []
    for m in sorted(ids):
        look = run.material(m)
        for crack, colour in ((0, look.surface), (1, look.interior)):
            specular = colour if look.metallic else (0.04, 0.04, 0.04)
            blocks.append("\n".join([
                f"newmtl {material_name(run, m, crack)}",
                "Ka 0 0 0", "Kd %.6g %.6g %.6g" % tuple(colour), "Ks %.6g %.6g %.6g" % tuple(specular),
                "Ns 50", "d 1", "illum 2"]))
    return "# fissure materials (linear RGB)\n" + "\n\n".join(blocks) + "\n"
