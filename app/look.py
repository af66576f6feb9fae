"""Scene spec -> render settings (camera, key light, style), and their record in the run folder
(render.json) so `fissure render DIR` can re-render without the scene or the simulation."""
from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

from render.atomic import write_json
from app.errors import UserError
from render.camera import Camera, Light
from render.style import Style

RENDER_JSON = "render.json"


def render_settings(spec) -> tuple[Camera, Light, Style, tuple[int, int]]:
    first = next(iter(spec.materials.values()))
    cam = Camera(position=tuple(spec.camera.position), target=tuple(spec.camera.target), up=tuple(spec.camera.up),
                 fov_deg=spec.camera.fov)
    light = Light(direction=tuple(spec.light.direction), intensity=spec.light.intensity, ambient=spec.light.ambient)
    r = spec.render
    style = Style(surface_color=tuple(first.color), interior_color=tuple(first.interior_color),
                  material_colors=tuple((tuple(m.color), tuple(m.interior_color)) for m in spec.materials.values()),
                  ground_color=tuple(r.ground_color), ground_height=spec.ground.height,
                  background_top=tuple(r.background_top), background_bottom=tuple(r.background_bottom),
                  supersample=r.supersample, shadow_map=r.shadow_map, ground=spec.ground.enabled)
    return cam, light, style, tuple(r.res)


def save(run_dir: Path, camera: Camera, light: Light, style: Style, res) -> None:
    write_json(run_dir / RENDER_JSON, {"camera": asdict(camera), "light": asdict(light), "style": asdict(style),
                                       "res": list(res)})


def load(run_dir: Path) -> tuple[Camera, Light, Style, tuple[int, int]]:
    path = Path(run_dir) / RENDER_JSON
    if not path.is_file():
        raise UserError(f"{path}: no such file (is {run_dir} the output folder of `fissure run`?)")
    try:
        data = json.loads(path.read_text())
        tup = lambda d: {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}  # noqa: E731
        return (Camera(**tup(data["camera"])), Light(**tup(data["light"])), Style(**tup(data["style"])),
                tuple(data["res"]))
    except (ValueError, KeyError, TypeError) as err:
        raise UserError(f"{path}: not a fissure render record ({err})") from None
