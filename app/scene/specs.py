"""Frozen dataclasses for a scene file. Each field read from the file carries its rule (and the
misspellings it answers to, and its meaning) in its metadata (sim.keys); app/scene/load.py reads
every table through these, and the physics tables are the simulation's own settings, so a key's
type, range, default and name live in one place. Vectors are tuples. The materials' and the
objects' tables are in app/scene/materials.py and app/scene/objects.py."""
from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from fissure.app.errors import UserError
from fissure.app.scene.materials import MaterialSpec
from fissure.app.scene.objects import (
    ObjectSpec,
)
from fissure.app.scene.values import CELL_SIZE, FRAMES, POSITIVE, RES, RGB, SEED, SHADOW_MAP, SUPERSAMPLE, VEC3, Vec3
from fissure.sim.fracture.settings import FractureSettings
from fissure.sim.keys import (Boolean, Choice, FolderName, Integer, Invalid, Keyframes, Real, Text, Vector, format_value,
                               key, suggest)
from fissure.sim.solver.settings import SolverSettings
from fissure.sim.terms import registry
from fissure.sim.terms.registry import GroundSettings, PieceContactSettings


@dataclass(frozen=True, kw_only=True)
class CameraSpec:
    position: Vec3 = key((0.0, 1.0, 3.0), VEC3, ("eye", "pos", "origin"),
            doc="eye position (m)")
    target: Vec3 = key((0.0, 0.0, 0.0), VEC3, ("look_at", "lookat", "center", "centre"),
            doc="point looked at (m)",
            range_text="!= `position`")
    up: Vec3 = key((0.0, 1.0, 0.0), Vector(3, Real(), nonzero=True),
            doc="up direction of the image",
            range_text="nonzero, not parallel to `target - position`")
    fov: float = key(40.0, Real(gt=1, lt=179), ("fovy", "field_of_view"),
            doc="vertical field of view (degrees)")
    path: tuple = key((), Keyframes(), ("eye_path", "dolly"),
            doc="the eye's displacement [t, dx, dy, dz] (s, m) at given times, linear in between (zero "
                "before a first keyframe after t = 0), held after the last: a camera that pulls back or "
                "tracks as the pieces fly; each frame is taken where the camera is at its time",
            default_text="none", range_text="t >= 0, increasing")
    target_path: tuple = key((), Keyframes(), ("look_at_path",),
            doc="the same for the point looked at", default_text="none", range_text="t >= 0, increasing")


@dataclass(frozen=True, kw_only=True)
class LightSpec:
    direction: Vec3 = key((-0.4, 1.0, 0.6), Vector(3, Real(), nonzero=True), ("dir",),
            doc="direction **towards** the key light (normalised by the renderer)")
    intensity: float = key(1.0, Real(ge=0), ("strength",),
            doc="key light intensity")
    ambient: float = key(0.25, Real(ge=0, le=1),
            doc="ambient light level")


@dataclass(frozen=True, kw_only=True)
class RenderSpec:
    res: tuple[int, int] = key((160, 120), RES, ("resolution", "size"),
            doc="output width, height (pixels); `--res WxH` overrides")
    supersample: int = key(2, SUPERSAMPLE, ("ssaa", "samples", "antialias"),
            doc="samples per pixel along each axis (2 = 2x2)")
    background_top: Vec3 = key((0.62, 0.70, 0.80), RGB,
            doc="RGB of the background at the top of the image")
    background_bottom: Vec3 = key((0.92, 0.93, 0.95), RGB,
            doc="RGB of the background at the bottom")
    ground_color: Vec3 = key((0.55, 0.55, 0.52), RGB, ("ground_colour", "floor_color"),
            doc="RGB albedo of the ground plane")
    shadow_map: int = key(1024, SHADOW_MAP, ("shadow_res", "shadow_map_size"),
            doc="shadow map resolution (texels per side)")
    surface: str = key("embedded", Choice(("embedded", "tets")), ("render_surface", "surface_mode"),
            doc="what the fragment files and the frames draw: `embedded`, each object's own surface (its shape, "
                "its surface file) carried by the tets and cut where they separate, each tet face drawn as "
                "`subdivisions`^2 triangles on the shape; or `tets`, the tets' own faces. An object read from a "
                "tet mesh file, and one whose faces already lie on its shape (a box), is drawn from its faces "
                "either way")
    clamps: bool = key(True, Boolean(), ("draw_constraints", "draw_clamps"),
            doc="draw each constraint's held end as a clamp in the colliders' colour (a box round the held "
                "nodes that stands out of the object where they reach its outside, moved as the constraint "
                "moves them, gone once released); `false` for constraints that hold a large part of a solid "
                "(a hand's grip) and `clamp_style` does not draw a hand")
    clamp_style: str = key("box", Choice(("box", "hand")), ("grip_style",),
            doc="how `clamps` draws a held end: `box`, the clamp's box; `hand`, a hand gripping the held part's "
                "free end from above (palm on top, fingers over the end, the forearm rising; a real hand's size, "
                "smaller on a narrower part), where the held part reaches the object's outside at one end; drawn "
                "only, the constraint holds its nodes as ever")
    subdivisions: int = key(3, Integer(ge=1, le=8), ("surface_subdivisions", "subdivide"),
            doc="with `surface = \"embedded\"`: each surface triangle of the tets is drawn as this many "
                "squared triangles (1: the tets' faces as they are)")


PROP_SHAPES = ("box", "sphere", "cylinder", "wedge")


@dataclass(frozen=True, kw_only=True)
class PropSpec:
    """[[props]]: a shape drawn in the colliders' colour that takes no part in the simulation (a
    stand under a roller, a table, a bench): set dressing."""

    shape: str = key(rule=Choice(PROP_SHAPES), aliases=("type", "kind"),
            doc="as a collider's (`[[colliders]]`): box = `size` its full extents; sphere = radius `size[0]`; "
                "cylinder = radius `size[0]`, length `size[1]` along local y; wedge as a collider's")
    size: Vec3 = key(rule=Vector(3, Real(ge=0)), aliases=("dimensions", "extent"),
            doc="dimensions (m) as `shape` says; unused components are ignored",
            range_text="each >= 0; the components the shape uses > 0")
    center: Vec3 = key((0.0, 0.0, 0.0), VEC3, ("position", "centre"), doc="centre (m)")
    rotation: Vec3 = key((0.0, 0.0, 0.0), VEC3, ("rotate", "euler"),
            doc="degrees about x, then y, then z (local to world)")
    name: str = key("", Text(nonempty=True), doc="name in messages", default_text='`"prop<i>"`',
            range_text="non-empty, unique")

    def check_keys(self, given) -> None:
        from fissure.sim.terms.contact.collider_spec import check_size

        check_size(self.shape, self.size)

    def rotation_matrix(self):
        from fissure.sim.terms.contact.collider_spec import euler_rotation

        return euler_rotation(self.rotation)

    def center_at(self, time: float):
        import numpy as np

        return np.asarray(self.center, dtype=np.float64)


@dataclass(frozen=True, kw_only=True)
class MeasureSpec:
    """[measure]: extra numbers for summary.json (app.run.bend)."""

    bend_axis: str = key("", Choice(("", "x", "y", "z")), ("bar_axis",),
            doc="the rest-space axis a bar lies along: measure its **bend angle**, the angle (degrees) between "
                "the current axes of its two end segments, each the best-fitting rotation (least squares, Kabsch) "
                "of its nodes from rest to now applied to the axis: 0 for a straight bar however it is moved, 90 "
                "for an L. `summary.json` gets `per_frame[].bend_angle` and, for the **first crack** (the first "
                "time step after which a face of the mesh has separated: three broken edges or a failed tet, not "
                "merely a broken edge), `bend_angle_at_first_crack`, `first_crack_step`, `first_crack_time` (null "
                "if nothing separated)",
            default_text="`\"\"` (none)")
    bend_end_length: float = key(0.05, POSITIVE, ("end_length", "end_segment"),
            doc="the end segments: the nodes whose rest coordinate along `bend_axis` lies within this of the "
                "lowest or the highest (m); each needs 3 nodes or more and they must not overlap (one line naming "
                "the key otherwise)")


@dataclass(frozen=True, kw_only=True)
class PresetSpec:
    """[presets.NAME]: overrides; None = leave the file's value."""

    name: str
    frames: int | None = key(None, FRAMES,
            doc="replaces `scene.frames`",
            default_text="(file's)")
    res: tuple[int, int] | None = key(None, RES, ("resolution",),
            doc="replaces `render.res`",
            default_text="(file's)")
    cell_size: float | None = key(None, CELL_SIZE, ("h", "spacing"),
            doc="replaces `cell_size` of every generated (shape) object; mesh objects are unchanged",
            default_text="(file's)")
    supersample: int | None = key(None, SUPERSAMPLE, ("ssaa",),
            doc="replaces `render.supersample`",
            default_text="(file's)")
    shadow_map: int | None = key(None, SHADOW_MAP, ("shadow_res", "shadow_map_size"),
            doc="replaces `render.shadow_map`",
            default_text="(file's)")
    fps: float | None = key(None, POSITIVE, ("frame_rate", "framerate"),
            doc="replaces `scene.fps`: fewer frames per second put more motion into each frame (a `golden` preset "
                "whose first frames show the tear); an error names `presets.NAME.fps`",
            default_text="(file's)",
            range_text="> 0; `scene.dt` must divide `1/fps` into whole substeps")


@dataclass(frozen=True, kw_only=True)
class SceneSpec:
    """A whole validated scene. The [scene] table's keys are the fields with rules."""

    name: str = key("", FolderName(),
            doc="name used in outputs (`out/NAME`) and in summary.json",
            default_text="the file's stem")
    description: str = key("", Text(),
            doc="one line shown by `fissure scenes`")
    source: Path
    seed: int = key(0, SEED, ("random_seed", "rng_seed"),
            doc="the one seed of every random draw (per-edge strengths, mesh jitter); `--seed` overrides")
    fps: float = key(25.0, POSITIVE, ("frame_rate", "framerate"),
            doc="frames per second of the output sequence (1/s)")
    frames: int = key(24, FRAMES, ("n_frames", "num_frames", "frame_count"),
            doc="number of frames to simulate and render")
    checkpoint_every: int | None = key(None, Integer(ge=0), ("checkpoint_interval", "checkpoint"),
            doc="write `checkpoint.npz` (what `fissure run --resume` continues from) after every this many "
                "frames; `0`: never. `--checkpoint-every` overrides",
            default_text="each frame while that costs under 5 % of the run")
    dt: float = key(5e-3, POSITIVE, ("timestep", "time_step"),
            doc="simulation time step (s). `1/(fps*dt)` must be a whole number (within 1e-6 relative): the "
                "substeps per frame")
    gravity: Vec3 = key((0.0, -9.81, 0.0), VEC3, ("g",),
            doc="gravitational acceleration (m/s²); +y is up")
    default_preset: str = key("", Text(), ("preset",),
            doc="preset applied when `--preset` is not given; must name a preset whenever the file has presets, "
                "`\"\"` when it has none",
            default_text="`\"quick\"` if a `[presets.quick]` exists, else `\"\"`",
            range_text="a `[presets.*]` name")
    materials: dict[str, MaterialSpec] = field(hash=False)
    objects: tuple[ObjectSpec, ...]
    constraints: tuple  # sim.model.constraints.Constraint
    props: tuple = field(default=(), hash=False)  # PropSpec: drawn, not simulated
    terms: dict = field(hash=False)  # registry name -> settings of the node and stencil terms (sim.terms.registry)
    solver: SolverSettings
    fracture: FractureSettings
    camera: CameraSpec
    light: LightSpec
    render: RenderSpec
    measure: MeasureSpec
    presets: dict[str, PresetSpec] = field(hash=False)
    preset: str = ""  # the preset applied by with_overrides ("" = none)
    settings: tuple = ()  # the `--set KEY=VALUE` texts applied (app.scene.overrides)
    pinned: frozenset = field(default=frozenset(), hash=False)  # paths those set that a preset leaves alone

    @property
    def ground(self) -> GroundSettings:
        return self.terms["ground"]

    @property
    def colliders(self) -> tuple:
        return self.terms["colliders"]

    @property
    def contact(self) -> PieceContactSettings:
        return self.terms["pieces"]

    @property
    def substeps_per_frame(self) -> int:
        """Whole number of dt per frame; the loader has checked 1/(fps*dt) is an integer."""
        return round(1.0 / (self.fps * self.dt))

    def with_overrides(self, preset: str | None = None, frames=None, res=None, seed=None,
                       checkpoint_every=None) -> "SceneSpec":
        """File < preset < CLI. `preset` None -> default_preset ("" = none). `res` may be a
        (W, H) pair or a "WxH" string. Meant for a spec fresh from load_scene."""
        name = self.default_preset if preset is None else preset
        spec = self._apply_preset(name) if name else self
        render = spec.render
        if res is not None:
            render = dataclasses.replace(render, res=_cli_value("--res", res, RES))
        return dataclasses.replace(
            spec,
            frames=spec.frames if frames is None else _cli_value("--frames", frames, FRAMES),
            seed=spec.seed if seed is None else _cli_value("--seed", seed, SEED),
            checkpoint_every=(spec.checkpoint_every if checkpoint_every is None
                              else _cli_value("--checkpoint-every", checkpoint_every, Integer(ge=0))),
            render=render,
        )

    def _apply_preset(self, name: str) -> "SceneSpec":
        if name not in self.presets:
            have = suggest(name, self.presets, have="have") if self.presets else "it has none"
            raise UserError(f"--preset {name}: no such preset in {self.source.name} ({have})")
        p = self.presets[name]
        objects = tuple(
            dataclasses.replace(o, cell_size=p.cell_size)
            if p.cell_size is not None and o.generated and ("objects", i, "cell_size") not in self.pinned else o
            for i, o in enumerate(self.objects)
        )

        def chosen(table: str, key: str, mine, theirs):  # file < preset < --set
            return mine if theirs is None or (table, key) in self.pinned else theirs

        render = dataclasses.replace(
            self.render,
            res=chosen("render", "res", self.render.res, p.res),
            supersample=chosen("render", "supersample", self.render.supersample, p.supersample),
            shadow_map=chosen("render", "shadow_map", self.render.shadow_map, p.shadow_map),
        )
        frames = chosen("scene", "frames", self.frames, p.frames)
        fps = chosen("scene", "fps", self.fps, p.fps)
        return dataclasses.replace(self, frames=frames, fps=fps, objects=objects, render=render, preset=name)

    def to_dict(self, path=str) -> dict:
        """Plain JSON data (summary.json): vectors as lists, paths as `path(p)` (their text), an
        infinite `until` as null; adds `substeps_per_frame`."""
        out = _plain(self, path)
        out.pop("pinned")  # (how the presets were applied: the values are in the rest)
        terms = out.pop("terms")
        out.update({registry.entry(name).table: value for name, value in terms.items()})
        out["substeps_per_frame"] = self.substeps_per_frame
        return out


def parse_res(text: str) -> tuple[int, int]:
    """`--res 640x480` -> (640, 480), checked by the rule of render.res."""
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", str(text))
    if not match:
        raise UserError(f"--res {text}: expected WxH, e.g. 640x480")
    return _cli_value("--res", (int(match[1]), int(match[2])), RES)


def _cli_value(flag: str, value, rule):
    """A command-line override checked by the same rule as the file key it replaces."""
    if rule is RES and isinstance(value, str):
        return parse_res(value)
    try:
        return rule.check(value)
    except Invalid:
        if rule is RES:
            shown = "x".join(map(format_value, value)) if isinstance(value, (tuple, list)) else format_value(value)
            raise UserError(f"--res {shown}: expected WxH with W, H {rule.item.bounds()}, e.g. 640x480") from None
        raise UserError(f"{flag} {format_value(value)}: expected {rule.describe()}") from None


def _plain(value, path=str):
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name), path) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {k: _plain(v, path) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v, path) for v in value]
    if isinstance(value, Path):
        return path(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
