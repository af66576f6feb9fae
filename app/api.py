"""fissure's Python API: a scene in, a run folder out, with the command line's own validation and
errors, as exceptions instead of exit statuses (docs/api.md).

    import fissure

    scene = fissure.load("slab", preset="quick", set={"materials.slab.strength": 3e6})
    run = fissure.run(scene, "out/slab", force=True, progress=lambda frame, frames, record: ...)
    run.summary["fragments"], run.frames[-1], run.fragments(12).positions

`fissure run` is this module's `run`, with the CLI's flags as its arguments. Nothing here installs
a signal handler or exits the process; Taichi is started (once per process) by the first run."""
from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from fissure.app.errors import NothingToDo, RunFailed, UserError

__all__ = ["Run", "RunFailed", "Scene", "UserError", "load", "open_run", "run", "run_strict", "scenes"]


@dataclass(frozen=True)
class Scene:
    """A validated scene with its preset and overrides applied (`spec`: app.scene.specs.SceneSpec,
    what the run reads)."""

    spec: object

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def preset(self) -> str:
        return self.spec.preset

    @property
    def frames(self) -> int:
        return self.spec.frames

    @property
    def fps(self) -> float:
        return self.spec.fps

    @property
    def seed(self) -> int:
        return self.spec.seed

    @property
    def settings(self) -> tuple[str, ...]:
        """The overrides as KEY=VALUE texts (what summary.json's `settings` records)."""
        return tuple(self.spec.settings)

    @property
    def materials(self) -> tuple[str, ...]:
        return tuple(self.spec.materials)

    def check(self) -> dict:
        """Mesh every object (cached, as a run would) and report what `fissure check --json`
        prints: tets, mesh quality, cells through the thinnest part, memory."""
        from fissure.app.build.images import check_images
        from fissure.app.build.inputs import build_parts
        from fissure.app.cli.scene import report
        from fissure.app.run.guards import check_resources

        estimate = check_resources(self.spec, None)
        check_images(self.spec)
        parts = build_parts(self.spec)
        found = report(self.spec, parts, estimate)
        found["warnings"] = [w for part in parts for w in part.warnings]
        return found


def scenes() -> dict[str, str]:
    """The built-in scenes: name -> one-line description."""
    from fissure.app.scene.load import builtin_scenes

    return {name: description for name, description, _path in builtin_scenes()}


def load(scene, *, preset: str | None = None, set: Mapping | Iterable[str] | None = None,  # noqa: A002
         frames: int | None = None, res=None, seed: int | None = None, checkpoint_every: int | None = None,
         folder=None) -> Scene:
    """A built-in scene's name, a .toml file, or a scene as a dict shaped like the TOML file (its
    relative file names are found in `folder`, default the working directory; its name is
    [scene] name, else "scene"). `preset`: quick, full, ... (None: the scene's default; "" none);
    `set`: overrides, {"materials.slab.strength": 3e6} or ["materials.slab.strength=3e6"], applied
    before validation exactly as `--set`; `frames`, `res` ((W, H) or "WxH"), `seed` and
    `checkpoint_every` as the flags. A bad scene raises UserError with the CLI's one line."""
    from fissure.app.scene.load import load_scene, parse_res, scene_from_table
    from fissure.app.scene.overrides import parse_setting

    settings = [parse_setting(text) for text in _setting_texts(set)]
    if isinstance(scene, Scene):
        raise UserError("load: scene is loaded already (load it again from its name, file or dict to change it)")
    if isinstance(scene, Mapping):
        base = Path(folder) if folder is not None else Path.cwd()
        spec = scene_from_table(_plain_table(scene), "scene dict", (base / "scene.toml").resolve(), settings)
    elif isinstance(scene, (str, os.PathLike)):
        spec = load_scene(os.fspath(scene), [s.text for s in settings])
    else:
        raise UserError(f"load: scene = {scene!r}: expected a scene name, a .toml file or a dict")
    if isinstance(res, str):
        res = parse_res(res)
    spec = spec.with_overrides(preset=preset, frames=frames, res=res, seed=seed, checkpoint_every=checkpoint_every)
    return Scene(spec)


def _setting_texts(given) -> list[str]:
    """Overrides as KEY=VALUE texts: a mapping's values are written as TOML values."""
    if given is None:
        return []
    if isinstance(given, str):
        raise UserError(f"set = {given!r}: expected a dict of key: value or a list of 'KEY=VALUE' texts")
    if isinstance(given, Mapping):
        return [f"{key}={toml_value(value, key)}" for key, value in given.items()]
    return [str(text) for text in given]


def toml_value(value, key) -> str:
    import json
    import math

    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)) and not (isinstance(value, float) and not math.isfinite(value)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v, key) for v in value) + "]"
    raise UserError(f"set {key} = {value!r}: expected a number, a string, a boolean or a list of them")


def _plain_table(table: Mapping) -> dict:
    """A copy made of dicts and lists only (a TOML document's own types), so that a caller's
    mapping is never edited."""
    if isinstance(table, Mapping):
        return {str(k): _plain_table(v) for k, v in table.items()}
    if isinstance(table, (list, tuple)):
        return [_plain_table(v) for v in table]
    return table


def run(scene, out=None, *, progress=None, force: bool = False, resume: bool = False, arch: str = "cpu",
        threads: int | None = None, precision: str = "f32", max_memory=None, export: Iterable[str] = (),
        video: bool = False, quiet: bool = True, **load_options) -> "Run":
    """Simulate and render `scene` (a Scene, or what `load` takes, with `load`'s keyword options)
    into `out` (default out/NAME), as `fissure run` does. `progress(frame, frames, record)` is
    called after each frame's files are written (`record`: the frame's summary.json entry); an
    exception from it stops the run, which keeps its frames so far and records itself as
    interrupted, and is raised again here. `quiet=False` prints the CLI's progress on stderr.
    Bad input raises UserError; a run that blows up or cannot write raises RunFailed. `arch`,
    `threads` and `precision` are Taichi's, fixed by the first run of the process."""
    if not isinstance(scene, Scene):
        scene = load(scene, **load_options)
    elif load_options:
        raise UserError(f"run: {', '.join(load_options)}: options of load, for a scene not loaded yet")
    out = Path(out) if out is not None else Path("out") / scene.name
    try:
        return run_strict(scene, out, progress=progress, force=force, resume=resume, arch=arch, threads=threads,
                          precision=precision, max_memory=max_memory, export=export, video=video, quiet=quiet)
    except NothingToDo:  # resume=True of a complete run: it is there
        return open_run(out)


def run_strict(scene: Scene, out: Path, *, progress=None, force: bool = False, resume: bool = False,
               arch: str = "cpu", threads: int | None = None, precision: str = "f32", max_memory=None,
               export: Iterable[str] = (), video: bool = False, quiet: bool = True) -> "Run":
    """`run` as `fissure run` needs it: a resume of a complete run raises NothingToDo (the CLI
    says so in one line and exits 0)."""
    from fissure.app.export.exporter import export_run, format_module
    from fissure.app.run.guards import check_resources, parse_memory
    from fissure.app.run.pipeline import CallerStopped, run_scene
    from fissure.app.runtime import check_settings

    spec = scene.spec
    export = [export] if isinstance(export, str) else list(export)
    check_settings(arch, threads, precision)
    for fmt in export:  # an unknown format or a missing library is refused before the run
        format_module(fmt)
    check_resources(spec, parse_memory(str(max_memory)) if max_memory is not None else None)
    runtime = _runtime(arch, threads, precision)
    try:
        run_scene(spec, out, runtime, quiet=quiet, force=force, resume=resume, tets="vtu" in export,
                  on_frame=progress)
    except CallerStopped as stop:
        raise stop.error from None
    for fmt in export:
        export_run(out, fmt, force=True)
    if video:
        from fissure.app.run.video import write_video

        write_video(out, spec.fps)
    return Run(out)


def _runtime(arch: str, threads, precision: str):
    from fissure.app.runtime import init_taichi

    try:
        return init_taichi(arch, threads, precision)
    except RuntimeError as err:  # Taichi is bound to the process's first settings
        raise UserError(f"arch={arch}, threads={threads}, precision={precision}: this process runs Taichi as "
                        f"the first run set it ({err}); start another process for other settings") from None


@dataclass(frozen=True)
class Run:
    """A run folder (docs/cli.md#outputs): its summary, frames and fragment files, read when asked."""

    folder: Path

    @property
    def summary(self) -> dict:
        """summary.json as it is now (a run in progress rewrites it after each frame)."""
        import json

        return json.loads((self.folder / "summary.json").read_text())

    @property
    def frames(self) -> list[Path]:
        """The PNG frames, frame 0 first."""
        from fissure.app.run.outputs import numbered

        return numbered(self.folder / "frames", ".png")

    @property
    def fragment_files(self) -> list[Path]:
        from fissure.app.run.outputs import numbered

        return numbered(self.folder / "fragments", ".ply")

    def fragments(self, frame: int):
        """Frame `frame`'s fragments (fissure.render.fragfile.FragmentFrame: positions, rest,
        velocities, fragment per vertex, faces, crack and material per face)."""
        from fissure.render.errors import RenderFileError
        from fissure.render.fragfile import read_fragments

        path = self._numbered("fragments", frame, ".ply")
        try:
            return read_fragments(path)
        except RenderFileError as err:
            raise UserError(str(err)) from None

    def image(self, frame: int):
        """Frame `frame`'s PNG as an RGB uint8 array (height, width, 3)."""
        from fissure.render.errors import RenderFileError
        from fissure.render.imageio import read_png

        try:
            return read_png(self._numbered("frames", frame, ".png"))
        except RenderFileError as err:
            raise UserError(str(err)) from None

    def export(self, format: str, frames: str | None = None, out=None, force: bool = False) -> Path:  # noqa: A002
        """As `fissure export`: obj, glb, vtu or usd; `frames` 'A:B'; returns what it wrote."""
        from fissure.app.export.exporter import export_run

        return export_run(self.folder, format, frames=frames, out=out, force=force)

    def _numbered(self, folder: str, frame: int, suffix: str) -> Path:
        path = self.folder / folder / f"{int(frame):04d}{suffix}"
        if not path.is_file():
            have = len(self.fragment_files)
            raise UserError(f"{path}: no such file (the run in {self.folder} has frames 0..{have - 1})")
        return path


def open_run(folder) -> Run:
    """The run folder of an earlier run (UserError if it is not one)."""
    from fissure.app.export.run_folder import open_run as open_folder

    return Run(open_folder(folder).path)
