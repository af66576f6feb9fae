"""Look of a frame: colours (linear RGB in [0, 1]), ground, background, sampling; and the
deterministic per-fragment tint that tells pieces apart."""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from fissure.render.looks import Look

GOLDEN = 0.6180339887498949  # hue step between consecutive fragment ids: neighbours in id differ most
PLASTIC = 0.7548776662466927  # a second irrational step, so brightness does not follow hue


@dataclass(frozen=True)
class Style:
    surface_color: tuple = (0.62, 0.60, 0.56)
    interior_color: tuple = (0.80, 0.42, 0.20)
    ground_color: tuple = (0.45, 0.46, 0.48)
    ground_height: float = 0.0
    background_top: tuple = (0.30, 0.42, 0.60)
    background_bottom: tuple = (0.80, 0.82, 0.85)
    supersample: int = 2  # s x s samples per pixel, box-filtered in linear space
    shadow_map: int = 1024  # texels per side
    ground: bool = True
    specular: float = 0.15
    shininess: float = 40.0
    # per material id: (surface colour, interior colour); ids past the end use the two above
    material_colors: tuple = ()
    collider_color: tuple = (0.35, 0.37, 0.40)  # kinematic colliders (app.run.collider_mesh)
    # per material id: its Look (render.looks); ids past the end, and "plain" looks, use the colours
    looks: tuple = ()

    def __post_init__(self):
        for name in ("surface_color", "interior_color", "ground_color", "background_top", "background_bottom",
                     "collider_color"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (3,) or not np.all((value >= 0) & (value <= 1)):
                raise ValueError(f"Style.{name} = {getattr(self, name)}: expected 3 linear RGB values in [0, 1]")
        pairs = np.asarray(self.material_colors, dtype=float).reshape(-1, 2, 3) if len(self.material_colors) else None
        if pairs is not None and not np.all((pairs >= 0) & (pairs <= 1)):
            raise ValueError(f"Style.material_colors = {self.material_colors}: expected (surface, interior) pairs of "
                             "3 linear RGB values in [0, 1]")
        object.__setattr__(self, "material_colors", tuple((tuple(s), tuple(i)) for s, i in (pairs if pairs is not None else [])))
        object.__setattr__(self, "looks", tuple(Look.from_dict(look) for look in self.looks))
        if int(self.supersample) != self.supersample or not 1 <= self.supersample <= 4:
            raise ValueError(f"Style.supersample = {self.supersample}: expected 1, 2, 3 or 4")
        if int(self.shadow_map) != self.shadow_map or not 16 <= self.shadow_map <= 8192:
            raise ValueError(f"Style.shadow_map = {self.shadow_map}: expected an integer in [16, 8192]")

    def colors_of(self, material: int) -> tuple:
        """(surface, interior) colour of a material id."""
        if material < len(self.material_colors):
            return self.material_colors[material]
        return self.surface_color, self.interior_color

    def as_dict(self) -> dict:
        """Plain JSON data (render.json); Style(**data) reads it back."""
        out = asdict(self)
        out["looks"] = [look.as_dict() for look in self.looks]
        return out


def fragment_tint(ids: np.ndarray, hue_strength: float, brightness: float) -> np.ndarray:
    """f32[n,3] multiplicative tint per fragment id: a hue from a cosine palette stepped by the
    golden ratio (mean 1 over the channels, each within 1 +- hue_strength) times a brightness
    factor within 1 +- brightness. Depends on the id only, so a fragment keeps its look."""
    ids = np.asarray(ids, dtype=np.float64)
    hue = np.mod(ids * GOLDEN, 1.0)
    palette = 0.5 + 0.5 * np.cos(2 * np.pi * (hue[:, None] + np.array([0.0, 1 / 3, 2 / 3])))
    shade = 1 + brightness * (2 * np.mod(ids * PLASTIC + 0.5, 1.0) - 1)
    return ((1 + hue_strength * (2 * palette - 1)) * shade[:, None]).astype(np.float32)


def face_albedo(fragment_of_face: np.ndarray, crack_face: np.ndarray, style: Style,
                material_of_face: np.ndarray | None = None) -> np.ndarray:
    """f32[k,3] linear albedo per triangle: its material's surface or interior colour, tinted by
    fragment."""
    ids = np.arange(int(fragment_of_face.max()) + 1 if len(fragment_of_face) else 0)
    tint = np.stack([fragment_tint(ids, 0.18, 0.15), fragment_tint(ids, 0.06, 0.05)], axis=1)  # [F, 2, 3]
    materials = np.zeros(len(fragment_of_face), np.int64) if material_of_face is None else material_of_face
    n_mat = int(materials.max()) + 1 if len(materials) else 1
    base = np.array([style.colors_of(m) for m in range(n_mat)], np.float32)  # [M, 2, 3]
    kind = np.minimum(crack_face, 1)
    albedo = base[materials, kind] * tint[fragment_of_face, kind]
    return np.clip(albedo, 0.0, 1.0).astype(np.float32)


LOOK_TINT = 0.15  # brightness range of a look's fragments at tint = 1: within 1 +- this


def look_tints(fragment_of_face: np.ndarray, crack_face: np.ndarray, strength: np.ndarray) -> np.ndarray:
    """f32[k,3] per-fragment tint of faces drawn with a look: brightness only (a hue would turn
    porcelain pink and gold green), within 1 +- LOOK_TINT * the look's `tint`, a third of that on
    crack faces. Depends on the fragment id only, as fragment_tint."""
    ids = np.asarray(fragment_of_face, np.float64)
    s = LOOK_TINT * np.asarray(strength, np.float64) * np.where(np.asarray(crack_face) > 0, 1 / 3, 1.0)
    shade = 1 + s * (2 * np.mod(ids * PLASTIC + 0.5, 1.0) - 1)
    return np.repeat(shade[:, None], 3, axis=1).astype(np.float32)
