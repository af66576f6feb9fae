"""What the picture is taken with: the camera, the key light, and the views (camera and shadow map)
the rasteriser projects through. Pure numpy; the kernels get a View as a Taichi struct argument."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Camera:
    """Perspective pinhole. `fov_deg` is the vertical field of view. Triangles with any vertex
    closer than `near` (along the view axis) are dropped, not clipped: fragments never come that
    close to a framing camera, and dropping keeps the rasteriser to one triangle in, one out."""

    position: tuple
    target: tuple
    up: tuple = (0.0, 1.0, 0.0)
    fov_deg: float = 40.0
    near: float = 1e-3
    # keyframed displacements [t, dx, dy, dz] (s, m) of the eye and of the point looked at, linear
    # in between, zero before a first keyframe after t = 0, held after the last (camera_at)
    path: tuple = ()
    target_path: tuple = ()

    def __post_init__(self):
        forward = np.subtract(self.target, self.position)
        if not np.all(np.isfinite(forward)) or np.linalg.norm(forward) == 0:
            raise ValueError(f"Camera: position {self.position} and target {self.target} must differ")
        if np.linalg.norm(np.cross(forward, self.up)) < 1e-9 * np.linalg.norm(forward) * np.linalg.norm(self.up):
            raise ValueError(f"Camera: up {self.up} is parallel to the view direction")
        if not 0 < self.fov_deg < 180:
            raise ValueError(f"Camera: fov_deg = {self.fov_deg}, expected in (0, 180)")
        if not self.near > 0:
            raise ValueError(f"Camera: near = {self.near}, expected > 0")
        for name in ("path", "target_path"):
            keys = np.asarray(getattr(self, name), dtype=np.float64).reshape(-1, 4) if getattr(self, name) else None
            if keys is not None and (keys[0, 0] < 0 or np.any(np.diff(keys[:, 0]) <= 0)):
                raise ValueError(f"Camera: {name} times must be >= 0 and increase")

    def at(self, time: float) -> "Camera":
        """The camera at `time`: its eye and target moved along their paths (itself without paths)."""
        if not self.path and not self.target_path:
            return self
        eye = np.add(self.position, _displacement(self.path, time))
        target = np.add(self.target, _displacement(self.target_path, time))
        return Camera(tuple(eye.tolist()), tuple(target.tolist()), self.up, self.fov_deg, self.near)


def _displacement(path, time: float) -> np.ndarray:
    if not path:
        return np.zeros(3)
    keys = np.asarray(path, dtype=np.float64).reshape(-1, 4)
    if keys[0, 0] > 0:
        keys = np.vstack([np.zeros(4), keys])
    return np.array([np.interp(time, keys[:, 0], keys[:, j]) for j in (1, 2, 3)])


@dataclass(frozen=True)
class Light:
    """A directional key light. `direction` points from the scene towards the light. The fill is
    an unshadowed light from the camera's side, `fill` times the key's intensity."""

    direction: tuple = (0.4, 1.0, 0.3)
    intensity: float = 1.0
    ambient: float = 0.25
    fill: float = 0.3

    def __post_init__(self):
        norm = np.linalg.norm(self.direction)
        if not np.isfinite(norm) or norm == 0:
            raise ValueError(f"Light: direction = {self.direction}, expected a non-zero vector")


@dataclass(frozen=True)
class View:
    """An orthonormal frame plus a projection to pixel coordinates (x right, y down, pixel
    (i, j) has its centre at (i + 0.5, j + 0.5)). Perspective: screen = c + scale * (x, -y) / z,
    scale = focal length in pixels. Orthographic: screen = c + scale * (x, -y), depth z."""

    origin: np.ndarray
    right: np.ndarray
    up: np.ndarray
    forward: np.ndarray
    scale: float
    cx: float
    cy: float
    near: float
    perspective: bool

    def project(self, points) -> np.ndarray:
        """f64[n,3]: pixel x, pixel y and view depth of world points (numpy twin of the kernel's
        projection; depth <= near means behind the camera)."""
        d = np.atleast_2d(points) - self.origin
        x, y, z = d @ self.right, d @ self.up, d @ self.forward
        if self.perspective:
            x, y = x / z, y / z
        return np.stack([self.cx + self.scale * x, self.cy - self.scale * y, z], axis=1)

    def as_struct(self) -> dict:
        return dict(origin=self.origin, right=self.right, up=self.up, forward=self.forward,
                    scale=self.scale, cx=self.cx, cy=self.cy, near=self.near, perspective=int(self.perspective))


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _frame(forward, up_hint):
    """Right-handed (right, up, forward) with `up` as close to `up_hint` as orthogonality allows."""
    forward = _unit(forward)
    right = _unit(np.cross(forward, up_hint))
    return right, np.cross(right, forward), forward


def camera_view(camera: Camera, width: int, height: int) -> View:
    right, up, forward = _frame(np.subtract(camera.target, camera.position), camera.up)
    focal = 0.5 * height / math.tan(math.radians(camera.fov_deg) / 2)
    return View(np.asarray(camera.position, float), right, up, forward, focal, width / 2, height / 2,
                camera.near, True)


def light_view(light: Light, points: np.ndarray, size: int) -> View:
    """Orthographic view along the key light, fit to `points` (scene corners and where their
    shadows land), with depth measured from just in front of the nearest point."""
    towards_light = _unit(light.direction)
    hint = (0.0, 0.0, 1.0) if abs(towards_light[1]) > 0.99 else (0.0, 1.0, 0.0)
    right, up, forward = _frame(-towards_light, hint)
    local = points @ np.stack([right, up, forward], axis=1)
    lo, hi = local.min(axis=0), local.max(axis=0)
    extent = max(hi[0] - lo[0], hi[1] - lo[1], 1e-6)
    pad = 0.02 * extent + 1e-6
    mid = (lo + hi) / 2
    origin = mid[0] * right + mid[1] * up + (lo[2] - pad) * forward
    scale = size / (extent + 2 * pad)
    return View(origin, right, up, forward, scale, size / 2, size / 2, 0.0, False)


def shadow_fit_points(lo, hi, ground_height: float, light: Light, ground: bool) -> np.ndarray:
    """What the shadow map must cover: the corners of the scene bounds [lo, hi] and, when there is
    a ground, the footprint of that box's shadow on it (corners projected along the light)."""
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    towards_light = _unit(light.direction)
    if not ground or towards_light[1] <= 0:
        return corners
    # grazing lights throw long shadows; cap the footprint at 4 scene sizes so the map keeps detail
    size = max(np.linalg.norm(hi - lo), 1e-3)
    drop = np.clip(corners[:, 1] - ground_height, 0, None)
    reach = np.minimum(drop / max(towards_light[1], 1e-6), 4 * size)
    landed = corners - reach[:, None] * towards_light
    landed[:, 1] = ground_height
    return np.concatenate([corners, landed])
