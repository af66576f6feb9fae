"""A run folder as the exports read it: its fragment files (a finished run's or the frames a
partly finished one has written), the frames chosen with `--frames`, the frame rate, and each
material's name and colours (render.json)."""
from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

from fissure.app.errors import UserError
from fissure.app.run.outputs import numbered
from fissure.render.errors import FrameFileError
from fissure.render.fragfile import read_fragments

DEFAULT_FPS = 25.0  # the scene's default, for a folder that records no frame rate
_STAMP = re.compile(rb"comment fissure frame (-?\d+) time (\S+)")
_FRAMES = re.compile(r"(\d*):(\d*)|(\d+)")
_METALS = ("gold", "alloy")  # looks drawn as metal


@dataclass(frozen=True)
class MaterialLook:
    """A material as the exports colour it: linear RGB of its outer and its crack faces."""

    name: str
    surface: tuple
    interior: tuple
    metallic: bool = False


@dataclass(frozen=True)
class RunFolder:
    path: Path
    scene: str
    files: tuple  # the chosen fragment files (NNNN.ply), in frame order
    fps: float
    materials: tuple  # MaterialLook per material id
    other: tuple = ((0.62, 0.60, 0.56), (0.80, 0.42, 0.20))  # (surface, interior) of any other id

    @property
    def frames(self) -> list[int]:
        return [int(p.stem) for p in self.files]

    def material(self, m: int) -> MaterialLook:
        """Material `m`'s look (for an id render.json does not list: material_<m>, in the colours the
        renderer gives it)."""
        if m < len(self.materials):
            return self.materials[m]
        return MaterialLook(f"material_{m}", *self.other)

    def each(self):
        """(frame number, FragmentFrame) of each chosen frame, read as it comes (the number is the
        file's, which names the outputs)."""
        for path in self.files:
            try:
                yield int(path.stem), read_fragments(path)
            except FrameFileError as err:
                raise UserError(str(err)) from None


def open_run(path, frames: str | None = None) -> RunFolder:
    """The run folder `path` with the frames `frames` selects ('A:B', 'A:', ':B' or 'N'; None: all);
    a one-line UserError for a folder that is not a run's or a selection it does not hold."""
    path = Path(path)
    if not path.is_dir():
        raise UserError(f"{path}: no such folder (expected the output folder of `fissure run`)")
    files = numbered(path / "fragments", ".ply")
    if not files:
        raise UserError(f"{path}: not a run folder (no fragments/NNNN.ply in it; expected the output folder "
                        f"of `fissure run`)")
    chosen = select_frames(files, frames)
    summary = _json(path / "summary.json")
    style = _json(path / "render.json").get("style")
    style = style if isinstance(style, dict) else {}
    other = tuple(tuple(style.get(k) or d) for k, d in zip(("surface_color", "interior_color"), RunFolder.other))
    return RunFolder(path=path, scene=str(summary.get("scene") or path.resolve().name), files=tuple(chosen),
                     fps=_fps(summary, files), materials=_materials(path), other=other)


def select_frames(files: list[Path], text: str | None) -> list[Path]:
    """The files of the frames `text` names: A:B is frames A to B - 1 (either end may be left out),
    N is frame N alone."""
    if text is None:
        return files
    have = f"the run has frames {int(files[0].stem)}..{int(files[-1].stem)}"
    match = _FRAMES.fullmatch(text.strip())
    if match is None:
        raise UserError(f"--frames {text}: expected A:B (frames A to B-1), A:, :B or one frame N; {have}")
    if match.group(3) is not None:
        lo, hi = int(match.group(3)), int(match.group(3)) + 1
    else:
        lo = int(match.group(1)) if match.group(1) else 0
        hi = int(match.group(2)) if match.group(2) else None
        if hi is not None and hi <= lo:
            raise UserError(f"--frames {text}: the end ({hi}) must be after the start ({lo})")
    chosen = [p for p in files if int(p.stem) >= lo and (hi is None or int(p.stem) < hi)]
    if not chosen:
        raise UserError(f"--frames {text}: selects none of the run's frames ({have})")
    return chosen


def _json(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _fps(summary: dict, files: list[Path]) -> float:
    """The scene's frame rate: summary.json's, else (a run stopped before it wrote one) the time
    stamp of a frame file after frame 0, frame k being at time k / fps."""
    fps = summary.get("fps")
    if isinstance(fps, (int, float)) and not isinstance(fps, bool) and fps > 0:
        return float(fps)
    for path in files:
        with open(path, "rb") as f:
            stamp = _STAMP.search(f.read(512))
        if stamp and int(stamp.group(1)) > 0:
            try:
                time = float(stamp.group(2))
            except ValueError:
                continue
            if time > 0:
                return int(stamp.group(1)) / time
    return DEFAULT_FPS


def _materials(path: Path) -> tuple:
    """Each material's name and colours from render.json (the looks' colours where a material has
    one): a folder without one gets none, and every material the default grey."""
    record = _json(path / "render.json")
    style = record.get("style") if isinstance(record.get("style"), dict) else {}
    pairs = style.get("material_colors") or []
    looks = style.get("looks") or []
    names = record.get("materials") or []
    out = []
    for m, pair in enumerate(pairs):
        surface, interior = tuple(pair[0]), tuple(pair[1])
        look = looks[m] if m < len(looks) and isinstance(looks[m], dict) else {}
        kind, params = look.get("kind", "plain"), look.get("params") or {}
        if kind != "plain":
            surface = tuple(params.get("crust_color") or params.get("color") or surface)
            interior = tuple(params.get("interior_color") or params.get("color") or interior)
        name = names[m] if m < len(names) else f"material_{m}"
        out.append(MaterialLook(_safe_name(name), surface, interior, kind in _METALS))
    return tuple(out)


def _safe_name(name: str) -> str:
    """A name every format takes (OBJ's usemtl ends at white space, USD's prim names are
    identifiers)."""
    safe = re.sub(r"[^A-Za-z0-9_]", "_", str(name))
    return safe if safe and not safe[0].isdigit() else f"m_{safe}"
