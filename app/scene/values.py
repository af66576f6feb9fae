"""The value rules the scene tables share (sim.keys rules), and the vector type of their fields."""
from fissure.sim.keys import Integer, Real, Vector

Vec3 = tuple[float, float, float]

# Rules shared by the file, the presets and the CLI overrides ("validated with the same rules").
FRAMES = Integer(ge=1)
RES = Vector(2, Integer(ge=16))
SUPERSAMPLE = Integer(ge=1, le=4)
CELL_SIZE = Real(gt=0)
SHADOW_MAP = Integer(ge=64, le=8192)
SEED = Integer(ge=0)
POSITIVE = Real(gt=0)
VEC3 = Vector(3, Real())
RGB = Vector(3, Real(ge=0, le=1))


UNIT = Real(ge=0, le=1)
LENGTH = Real(gt=0)
