"""`fissure render DIR --camera KEY=VALUE ...`: a recorded camera changed for a re-render, each
value checked by the rule of the scene's `[camera]` key of the same name (app.scene.specs.CameraSpec:
position, target, up, fov and their aliases), vectors written `x,y,z`."""
from __future__ import annotations

import dataclasses

from fissure.app.errors import UserError
from fissure.app.scene.specs import CameraSpec
from fissure.render.camera import Camera
from fissure.sim.keys import Invalid, file_keys

# render.camera.Camera's name for a CameraSpec key where they differ
_CAMERA_FIELD = {"fov": "fov_deg"}
_SCENE_ONLY = ("path", "target_path")  # keyframe lists, not one x,y,z


def _key_names() -> dict[str, str]:
    """Every name --camera takes (keys and aliases) -> the CameraSpec key."""
    names = {}
    for name, f in file_keys(CameraSpec).items():
        names[name] = name
        names.update({alias: name for alias in f.metadata["aliases"]})
    return names


def changed_camera(camera: Camera, items: list[str]) -> Camera:
    """`camera` with the KEY=VALUE items applied; one line naming the item that is wrong."""
    names, rules = _key_names(), file_keys(CameraSpec)
    changes = {}
    for item in items:
        name, sep, text = item.partition("=")
        key = names.get(name.strip())
        if not sep or key is None:
            raise UserError(f"--camera {item}: expected KEY=VALUE with KEY one of "
                            f"{', '.join(k for k in rules if k not in _SCENE_ONLY)} "
                            "(e.g. position=1,0.5,2 target=0,0.3,0 fov=35)")
        if key in _SCENE_ONLY:
            raise UserError(f"--camera {item}: {key} is a list of keyframes: set it in the scene's [camera] table")
        parts = [p.strip() for p in text.split(",")]
        try:
            value = [float(p) for p in parts] if len(parts) > 1 else float(parts[0])
            value = rules[key].metadata["rule"].check(value)
        except ValueError:
            raise UserError(f"--camera {item}: {text!r} is not a number or x,y,z") from None
        except Invalid as err:
            raise UserError(f"--camera {item}: {err}") from None
        changes[_CAMERA_FIELD.get(key, key)] = tuple(value) if isinstance(value, (list, tuple)) else value
    try:
        return dataclasses.replace(camera, **changes)
    except ValueError as err:  # (the camera's own check: position = target, up along the view)
        raise UserError(f"--camera {' '.join(items)}: {str(err).removeprefix('Camera: ')}") from None
