"""A small valid scene of our own for the scene-file tests, and a fixture that loads scene texts
(import as `from scenekit import ...`; the `load` fixture that writes and loads a scene text is in
conftest.py)."""
# the slab asset may be retuned; these tests must not follow it
BASE = """\
[scene]
frames = 10
dt = 5e-3

[materials.slab]
E = 1e8
nu = 0.45
density = 1e3
strength = 2e6

[[objects]]
material = "slab"
size = [1.0, 0.125, 0.5]

[[constraints]]
name = "hinge"
type = "fixed"
region_min = [-0.6, 0.1, -0.4]
region_max = [-0.47, 0.5, 0.4]

[[constraints]]
name = "grip"
type = "kinematic"
region_min = [0.47, 0.1, -0.4]
region_max = [0.6, 0.5, 0.4]
velocity = [0.3, 0.25, 0.0]

[camera]
position = [0.0, 1.0, 3.0]
up = [0.0, 1.0, 0.0]

[presets.quick]
frames = 20
res = [64, 48]
cell_size = 0.1
"""


def edit(old, new):
    assert old in BASE, old
    return BASE.replace(old, new, 1)


