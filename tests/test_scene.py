"""Scene files: the slab parses to Table 2 of Mandal et al. 2022, defaults are the documented ones, and each
kind of bad input gives its exact one-line message."""
import dataclasses
import json
import math

import numpy as np
import pytest
from scenekit import BASE, edit

from fissure.app.errors import UserError
from fissure.app.paths import repo_root
from fissure.app.scene.load import builtin_scenes, load_scene, parse_res, resolve_scene_path
from fissure.sim.keys import format_number


def test_slab_is_table_2_of_mandal_2022():
    spec = load_scene("slab")
    slab = spec.materials["slab"]
    assert (slab.E, slab.nu, slab.density, slab.strength, slab.weibull_shape) == (1e8, 0.45, 1e3, 2e6, 6.0)
    assert (spec.dt, spec.fps, spec.substeps_per_frame) == (5e-3, 25.0, 8)
    assert spec.source == repo_root() / "assets" / "scenes" / "slab.toml"
    (box,) = spec.objects
    assert box.generated and box.size == (1.0, 0.125, 0.5) and box.center == (0.0, 0.3, 0.0)
    assert spec.default_preset == "quick" and set(spec.presets) == {"quick", "full"}
    quick, full = spec.with_overrides(), spec.with_overrides(preset="full")
    assert (quick.frames, quick.render.res, quick.objects[0].cell_size) == (24, (160, 120), 0.0625)
    assert (full.frames, full.render.res, full.objects[0].cell_size) == (96, (1280, 720), 0.0215)


def test_slab_constraints_hold_whole_end_strips():
    """The hinge holds every rest position with x < -0.42 on the box (all y, z), the grip every
    one with x > 0.42 and moves it; neither reaches the other end."""
    spec = load_scene("slab")
    (box,) = spec.objects
    lo = [c - s / 2 for c, s in zip(box.center, box.size)]
    hi = [c + s / 2 for c, s in zip(box.center, box.size)]
    hinge, grip = spec.constraints
    assert (hinge.name, hinge.type, grip.name, grip.type) == ("hinge", "fixed", "grip", "kinematic")
    for c, sign in ((hinge, -1), (grip, 1)):
        for axis in (1, 2):
            assert c.region_min[axis] < lo[axis] and c.region_max[axis] > hi[axis]
        inner = c.region_max[0] if sign < 0 else c.region_min[0]
        assert math.isclose(inner, 0.42 * sign)
        assert (c.region_min[0] < lo[0]) if sign < 0 else (c.region_max[0] > hi[0])
    assert grip.velocity == (0.1, 0.2, 0.0) and math.isinf(grip.until)
    assert spec.ground.enabled and spec.ground.height == 0.0 and lo[1] > spec.ground.height


def test_defaults_are_the_documented_ones(load):
    spec = load('[materials.m]\nE = 1\nnu = 0\ndensity = 1\nstrength = 1\n[[objects]]\nmaterial = "m"\n')
    assert (spec.name, spec.description, spec.seed, spec.fps, spec.frames, spec.dt) == ("slab", "", 0, 25.0, 24, 5e-3)
    assert spec.gravity == (0.0, -9.81, 0.0) and spec.default_preset == "" and spec.presets == {}
    m = spec.materials["m"]
    assert (m.terms, m.weibull_shape, m.strength_correlation_length) == (("stable_neohookean",), 8.0, 0.0)
    assert m.color == (0.75, 0.72, 0.68) and m.interior_color == (0.85, 0.45, 0.35)
    assert (m.fibre_stiffness, m.strength_across, m.strength_exponent) == (0.0, None, 8.0)
    assert (m.yield_stress, m.flow_rate, m.hardening) == (math.inf, 1.0, 0.0) and not m.plastic
    (o,) = spec.objects
    assert (o.name, o.shape, o.size, o.center, o.cell_size, o.jitter, o.mesh, o.scale) == (
        "object0", "box", (1.0, 1.0, 1.0), (0.0, 0.0, 0.0), 0.05, 0.15, None, 1.0)
    assert spec.constraints == ()
    assert (spec.ground.enabled, spec.ground.height, spec.ground.stiffness, spec.ground.friction) == (True, 0.0, 1.0, 0.5)
    s = spec.solver
    assert (s.newton_max_iters, s.newton_tol, s.cg_max_iters, s.cg_tol, s.cg_check_every, s.line_search) == (
        16, 1e-3, 500, 1e-4, 8, True)
    assert (spec.fracture.enabled, spec.fracture.max_break_fraction) == (True, 1.0)
    assert (spec.camera.position, spec.camera.target, spec.camera.up, spec.camera.fov) == (
        (0.0, 1.0, 3.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 40.0)
    assert (spec.light.direction, spec.light.intensity, spec.light.ambient) == ((-0.4, 1.0, 0.6), 1.0, 0.25)
    r = spec.render
    assert (r.res, r.supersample, r.shadow_map) == ((160, 120), 2, 1024)
    assert (r.background_top, r.background_bottom, r.ground_color) == (
        (0.62, 0.70, 0.80), (0.92, 0.93, 0.95), (0.55, 0.55, 0.52))
    assert spec.substeps_per_frame == 8 and spec.with_overrides() == spec


BAD = [
    # out of range, open interval
    (("nu = 0.45", "nu = 0.5"), "slab.toml: materials.slab.nu = 0.5: must be in (-1, 0.5)"),
    # unknown key: a synonym, a misspelling, and no close match
    (("E = 1e8", "youngs = 1e8"), "slab.toml: materials.slab.youngs = 1e8: unknown key (did you mean 'E'?)"),
    (("E = 1e8", "E = 1e8\ndensty = 2"), "slab.toml: materials.slab.densty = 2: unknown key (did you mean 'density'?)"),
    (("[camera]", "[contact]\nacross_cracks = true\n[camera]"),
     "slab.toml: contact.across_cracks = true: needs contact.pieces = true (it is contact of a piece with itself)"),
    (("[camera]", "[contact]\npieces = true\nacross_cracks = 1\n[camera]"),
     "slab.toml: contact.across_cracks = 1: expected true or false"),
    (("[camera]", "[camera]\nzoom = 2"),
     "slab.toml: camera.zoom = 2: unknown key (allowed: position, target, up, fov, path, target_path)"),
    (("[camera]", "[camera]\npath = [[0.5, 0, 0.1], [1.0, 0, 0.2, 0.3]]"),
     "slab.toml: camera.path[0] = [0.5, 0, 0.1]: expected [t, x, y, z] (expected a list of 4 numbers)"),
    (("[camera]", "[camera]\ntarget_path = [[1.0, 0, 0, 0], [0.5, 0, 0, 1]]"),
     "slab.toml: camera.target_path[1] = [0.5, 0, 0, 1]: times must be >= 0 and increase"),
    (("[scene]", "frames = 3\n[scene]"), "slab.toml: frames = 3: unknown key (did you mean 'scene.frames'?)"),
    (("[materials.slab]", "[materail.slab]"), "slab.toml: materail: unknown table (did you mean 'materials'?)"),
    # missing
    (("E = 1e8\n", ""), "slab.toml: materials.slab.E: missing (expected a number > 0)"),
    (("[[objects]]\nmaterial = \"slab\"\nsize = [1.0, 0.125, 0.5]\n", ""),
     "slab.toml: objects: missing (expected at least one [[objects]] table)"),
    # wrong type: strings and bools are not numbers, a float is not an integer
    (("frames = 10", 'frames = "ten"'), 'slab.toml: scene.frames = "ten": expected an integer >= 1'),
    (("frames = 10", "frames = true"), "slab.toml: scene.frames = true: expected an integer >= 1"),
    (("frames = 10", "frames = 10.0"), "slab.toml: scene.frames = 10.0: expected an integer >= 1"),
    (("E = 1e8", "E = false"), "slab.toml: materials.slab.E = false: expected a number > 0"),
    (("frames = 10", "frames = 0"), "slab.toml: scene.frames = 0: must be >= 1"),
    (("[camera]", "[camera]\nfov = nan"), "slab.toml: camera.fov = nan: must be a finite number in (1, 179)"),
    (("res = [64, 48]", "res = [64, 8]"), "slab.toml: presets.quick.res[1] = 8: must be >= 16"),
    (("res = [64, 48]", "res = [64]"), "slab.toml: presets.quick.res = [64]: expected a list of 2 integers >= 16"),
    (("[camera]", "[render]\nsupersample = 5\n[camera]"), "slab.toml: render.supersample = 5: must be in 1..4"),
    (("velocity = [0.3, 0.25, 0.0]", 'velocity = [0.3, "up", 0.0]'),
     'slab.toml: constraints[1].velocity[1] = "up": expected a number'),
    (('type = "kinematic"', 'type = "kinematik"'),
     "slab.toml: constraints[1].type = \"kinematik\": must be one of \"fixed\", \"kinematic\" (did you mean 'kinematic'?)"),
    (("[scene]", "scene = 3\n[solver]"), "slab.toml: scene = 3: expected a table"),
    # bad TOML, with tomllib's position and reason
    (("dt = 5e-3", "dt = = 5e-3"), "slab.toml: invalid TOML at line 3, column 6: Invalid value"),
    # cross-key rules
    (('material = "slab"', 'material = "wood"'), 'slab.toml: objects[0].material = "wood": no such material (have: slab)'),
    (('type = "fixed"', 'type = "fixed"\nvelocity = [0, 1, 0]'),
     'slab.toml: constraints[0].velocity = [0, 1, 0]: only for type = "kinematic" (this constraint is "fixed")'),
    (('type = "fixed"', 'type = "fixed"\nangular_velocity = [3.0, 0, 0]'),
     'slab.toml: constraints[0].angular_velocity = [3.0, 0, 0]: only for type = "kinematic" (this constraint is "fixed")'),
    (('type = "fixed"', 'type = "fixed"\npivot = [0, 0.3, 0]'),
     'slab.toml: constraints[0].pivot = [0, 0.3, 0]: only for type = "kinematic" (this constraint is "fixed")'),
    (("velocity = [0.3, 0.25, 0.0]", "velocity = [0.3, 0.25, 0.0]\nangular_velocity = 3.0"),
     "slab.toml: constraints[1].angular_velocity = 3.0: expected a list of 3 numbers"),
    (("velocity = [0.3, 0.25, 0.0]", "velocity = [0.3, 0.25, 0.0]\nomega = [3.0, 0, 0]"),
     "slab.toml: constraints[1].omega = [3.0, 0, 0]: unknown key (did you mean 'angular_velocity'?)"),
    (("region_max = [-0.47, 0.5, 0.4]", "region_max = [-0.47, 0.1, 0.4]"),
     "slab.toml: constraints[0].region_max = [-0.47, 0.1, 0.4]: must be > constraints[0].region_min = "
     "[-0.6, 0.1, -0.4] in every component"),
    (('name = "grip"', 'name = "hinge"'), 'slab.toml: constraints[1].name = "hinge": duplicate name (constraints[0] has it too)'),
    (("up = [0.0, 1.0, 0.0]", "up = [0.0, -2.0, -6.0]"),
     "slab.toml: camera.up = [0.0, -2.0, -6.0]: must not be parallel to camera.target - camera.position = "
     "[0.0, -1.0, -3.0]"),
    (("dt = 5e-3", "dt = 3e-3"),
     "slab.toml: scene.dt = 0.003: must divide the frame time 1/scene.fps = 0.04 s into a whole number of "
     "substeps (1/(scene.fps*scene.dt) = 13.3333)"),
    (("dt = 5e-3", "dt = 5e-3\ndefault_preset = \"fast\""),
     'slab.toml: scene.default_preset = "fast": no such preset (have: quick)'),
    (("size = [1.0, 0.125, 0.5]", 'shape = "box"\nmesh = "rock.msh"'),
     'slab.toml: objects[0].mesh = "rock.msh": not with objects[0].shape (give exactly one of shape / mesh / surface)'),
    (("size = [1.0, 0.125, 0.5]", "size = [1.0, 0.125, 0.5]\nscale = 2"),
     'slab.toml: objects[0].scale = 2: only for mesh and surface objects (this one is shape = "box")'),
    # fibres: the material and the object's fibre table must agree, and the table is checked
    (("strength = 2e6", "strength = 2e6\nfibre_stiffness = -1"),
     "slab.toml: materials.slab.fibre_stiffness = -1: must be >= 0"),
    (("strength = 2e6", "strength = 2e6\nfibre_stiffness = 2"),
     'slab.toml: objects[0]: needs a fibre table: its material \'slab\' has fibre_stiffness = 2.0 (e.g. fibre = '
     '{ field = "uniform", direction = [1, 0, 0] })'),
    (("strength = 2e6", "strength = 2e6\nstrength_across = 2e5"),
     'slab.toml: objects[0]: needs a fibre table: its material \'slab\' has strength_across = 2e5 (e.g. fibre = '
     '{ field = "uniform", direction = [1, 0, 0] })'),
    (("strength = 2e6", "strength = 2e6\nstrength_across = 0"), "slab.toml: materials.slab.strength_across = 0: must be > 0"),
    (("strength = 2e6", "strength = 2e6\nstrength_exponent = 4"),
     "slab.toml: materials.slab.strength_exponent = 4: only for materials with strength_across (this one's strength "
     "does not depend on direction)"),
    (("size = [1.0, 0.125, 0.5]", 'size = [1.0, 0.125, 0.5]\nfibre = { field = "uniform" }'),
     "slab.toml: objects[0].fibre: its material 'slab' has neither fibre_stiffness > 0 nor strength_across, so there "
     "are no fibres to orient (give the material fibre_stiffness > 0 or strength_across, or drop the table)"),
    (("size = [1.0, 0.125, 0.5]", 'size = [1.0, 0.125, 0.5]\nfiber = { field = "uniform" }'),
     "slab.toml: objects[0].fiber: unknown table (did you mean 'fibre'?)"),
    # regions
    (("size = [1.0, 0.125, 0.5]", 'size = [1.0, 0.125, 0.5]\n[[objects.regions]]\nmaterial = "wood"'),
     'slab.toml: objects[0].regions[0].material = "wood": no such material (have: slab)'),
    (("size = [1.0, 0.125, 0.5]", 'size = [1.0, 0.125, 0.5]\n[[objects.regions]]\nmaterial = "slab"\nradius = 0.1'),
     'slab.toml: objects[0].regions[0].radius = 0.1: only for shape = "sphere" or "cylinder" (this region is shape = '
     '"box")'),
    (("size = [1.0, 0.125, 0.5]", 'size = [1.0, 0.125, 0.5]\n[[objects.regions]]\nmaterial = "slab"\nshape = "cone"'),
     'slab.toml: objects[0].regions[0].shape = "cone": must be one of "box", "sphere", "cylinder"'),
    (("size = [1.0, 0.125, 0.5]", 'size = [1.0, 0.125, 0.5]\n[[objects.regions]]\nmaterial = "slab"\n'
      'shape = "sphere"\nradius = -1'), "slab.toml: objects[0].regions[0].radius = -1: must be > 0"),
    (("size = [1.0, 0.125, 0.5]", 'size = [1.0, 0.125, 0.5]\nregions = 3'),
     "slab.toml: objects[0].regions = 3: expected an array of tables ([[objects.regions]])"),
    # impurity layers
    (("size = [1.0, 0.125, 0.5]", 'size = [1.0, 0.125, 0.5]\n[[objects.impurity]]\nstrength_scale = 0.5'),
     "slab.toml: objects[0].impurity[0]: give exactly one of image, slices, procedural"),
    (("size = [1.0, 0.125, 0.5]", 'size = [1.0, 0.125, 0.5]\n[[objects.impurity]]\nprocedural = "noise"\n'
      'slices = "ct"\nstrength_scale = 0.5'),
     "slab.toml: objects[0].impurity[0]: give exactly one of image, slices, procedural (it has slices, procedural)"),
    (("size = [1.0, 0.125, 0.5]", 'size = [1.0, 0.125, 0.5]\n[[objects.impurity]]\nprocedural = "noise"'),
     "slab.toml: objects[0].impurity[0]: does nothing: give strength_scale or stiffness_scale (the factors where "
     "the impurity is 1)"),
    (("size = [1.0, 0.125, 0.5]", 'size = [1.0, 0.125, 0.5]\n[[objects.impurity]]\nprocedural = "noise"\n'
      'width = 0.1\nstrength_scale = 0.5'),
     'slab.toml: objects[0].impurity[0].width = 0.1: only for procedural = "gaussian_band" layers (this one is '
     'procedural = "noise")'),
    (("size = [1.0, 0.125, 0.5]", 'size = [1.0, 0.125, 0.5]\n[[objects.impurity]]\nprocedural = "noise"\n'
      'octaves = 9\nstrength_scale = 0.5'), "slab.toml: objects[0].impurity[0].octaves = 9: must be in 1..8"),
    (("size = [1.0, 0.125, 0.5]", 'size = [1.0, 0.125, 0.5]\n[[objects.impurity]]\nprocedural = "spots"\n'
      'strength_scale = 0.5'),
     'slab.toml: objects[0].impurity[0].procedural = "spots": must be one of "gaussian_band", "noise"'),
    (("size = [1.0, 0.125, 0.5]", 'size = [1.0, 0.125, 0.5]\n[[objects.impurity]]\nslices = "ct"\n'
      'strength_scale = 0.5'),
     'slab.toml: objects[0].impurity[0].projection = "planar": volume goes with slices (a stack of images), and '
     'slices with projection = "volume"'),
    (("size = [1.0, 0.125, 0.5]", 'size = [1.0, 0.125, 0.5]\n[[objects.impurity]]\nprocedural = "gaussian_band"\n'
      'axis = "w"\nstrength_scale = 0.5'),
     'slab.toml: objects[0].impurity[0].axis = "w": expected "x", "y", "z" or a nonzero list of 3 numbers'),
    (("size = [1.0, 0.125, 0.5]", 'size = [1.0, 0.125, 0.5]\n[[objects.impurity]]\nprocedural = "noise"\n'
      'strength_scale = 0'), "slab.toml: objects[0].impurity[0].strength_scale = 0: must be > 0"),
    (("dt = 5e-3", "dt = 5e-3\n[fracture]\nrandom_graph = 1"),
     "slab.toml: fracture.random_graph = 1: expected true or false"),
    # plasticity
    (("strength = 2e6", "strength = 2e6\nyield_stress = 0"), "slab.toml: materials.slab.yield_stress = 0: must be > 0"),
    (("strength = 2e6", "strength = 2e6\nyield_stress = 1e5\nflow_rate = 1.5"),
     "slab.toml: materials.slab.flow_rate = 1.5: must be in (0, 1]"),
    (("strength = 2e6", "strength = 2e6\nyield_stress = 1e5\nhardening = -1"),
     "slab.toml: materials.slab.hardening = -1: must be >= 0"),
    (("strength = 2e6", "strength = 2e6\nhardening = 3"),
     "slab.toml: materials.slab.hardening = 3: only for plastic materials (give a finite yield_stress)"),
    (("strength = 2e6", "strength = 2e6\nhardening_modulus = 1e8"),
     "slab.toml: materials.slab.hardening_modulus = 1e8: only for plastic materials (give a finite yield_stress)"),
]
FIBROUS = [(("strength = 2e6", "strength = 2e6\nfibre_stiffness = 2"),
            ("size = [1.0, 0.125, 0.5]", f"size = [1.0, 0.125, 0.5]\nfibre = {table}"), message)
           for table, message in [
    ('{ field = "uniform", direction = [0, 0, 0] }', "slab.toml: objects[0].fibre.direction = [0, 0, 0]: must not be the zero vector"),
    ('{ field = "uniform", direction = [1, nan, 0] }', "slab.toml: objects[0].fibre.direction[1] = nan: must be a finite number"),
    ('{ field = "radial" }', None),
    ('{ field = "spiral" }', 'slab.toml: objects[0].fibre.field = "spiral": must be one of "uniform", "radial", '
     '"circumferential", "mesh", "image"'),
    ('{ direction = [1, 0, 0] }', 'slab.toml: objects[0].fibre.field: missing (expected one of "uniform", "radial", '
     '"circumferential", "mesh", "image")'),
    ('{ field = "uniform", axis = [1, 0, 0] }', 'slab.toml: objects[0].fibre.axis = [1, 0, 0]: only for field = '
     '"radial" or "circumferential" or "image" (this one is field = "uniform")'),
    ('{ field = "circumferential", axis = [0, 0, 0] }', "slab.toml: objects[0].fibre.axis = [0, 0, 0]: must not be the zero vector"),
    ('{ field = "mesh" }', 'slab.toml: objects[0].fibre.field = "mesh": only for objects read from a mesh file (this one '
     'is a generated shape)'),
    ('"uniform"', 'slab.toml: objects[0].fibre = "uniform": expected a table, e.g. { field = "uniform", direction = [1, 0, 0] }'),
]]


def test_an_impurity_image_must_exist_relative_to_the_scene_file(load, tmp_path):
    text = edit("size = [1.0, 0.125, 0.5]", 'size = [1.0, 0.125, 0.5]\n[[objects.impurity]]\nimage = "none.png"\n'
                'strength_scale = 0.5')
    with pytest.raises(UserError, match=r'^slab.toml: objects\[0\].impurity\[0\].image = "none.png": no such image '
                                        r'file \(.*none.png\)$'):
        load(text)
    (tmp_path / "none.png").mkdir()
    with pytest.raises(UserError, match=r'^slab.toml: objects\[0\].impurity\[0\].image = "none.png": is a folder '
                                        r'\(.*none.png\), expected an image file$'):
        load(text)
    with pytest.raises(UserError, match=r'^slab.toml: objects\[0\].impurity\[0\].image = "x+\.\.\.: not a usable '
                                        r'file name \(File name too long\)$'):
        load(text.replace("none.png", "x" * 300 + ".png"))


@pytest.mark.parametrize("material, table, message", FIBROUS, ids=[str(t[1][1])[40:80] for t in FIBROUS])
def test_fibre_tables_are_checked(load, material, table, message):
    text = BASE.replace(*material, 1).replace(*table, 1)
    if message is None:
        (o,) = load(text).objects
        assert o.fibre.field == "radial" and o.fibre.axis == (0.0, 1.0, 0.0) and o.fibre.origin == (0.0, 0.0, 0.0)
        return
    with pytest.raises(UserError) as err:
        load(text)
    assert str(err.value) == message


@pytest.mark.parametrize("change, message", BAD, ids=[m.split(": ", 1)[1][:40] for _, m in BAD])
def test_bad_scene_gives_its_one_line_message(load, change, message):
    with pytest.raises(UserError) as err:
        load(edit(*change))
    assert str(err.value) == message
    assert "\n" not in str(err.value)


def test_mesh_objects(load, tmp_path):
    """A mesh path is relative to the scene file, must exist, and excludes shape-only keys."""
    (tmp_path / "scenes").mkdir()
    (tmp_path / "scenes" / "rock.msh").write_text("stand-in: only its existence is checked here\n")
    text = edit("size = [1.0, 0.125, 0.5]", 'mesh = "rock.msh"\nscale = 2.0')
    spec = load(text, name="scenes/rock.toml")
    (o,) = spec.objects
    assert o.mesh == tmp_path / "scenes" / "rock.msh" and not o.generated and o.shape == "" and o.scale == 2.0
    # a preset's cell_size is for generated objects only
    assert spec.with_overrides(preset="quick").objects[0].cell_size == o.cell_size
    with pytest.raises(UserError, match=r"^scenes/nope.toml: objects\[0\].mesh = \"nope.msh\": no such file \("):
        load(text.replace("rock.msh", "nope.msh"), name="scenes/nope.toml")
    with pytest.raises(UserError, match=r"^slab.toml: objects\[0\].mesh = \"rock.obj\": expected a .msh, .vtu, .vtk"):
        load(text.replace("rock.msh", "rock.obj"))
    with pytest.raises(UserError, match=r"^slab.toml: objects\[0\].cell_size = 0.1: only for generated shapes"):
        load(text.replace("scale = 2.0", "scale = 2.0\ncell_size = 0.1"))


def test_missing_files_name_the_built_in_scenes(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    names = ", ".join(name for name, _, _ in builtin_scenes())
    assert "slab" in names.split(", ")  # among the other built-in scenes, in order of their names
    cases = {"nosuch.toml": f"nosuch.toml: no such scene file (built-in scenes: {names})",
             "slb": "slb: no such scene file or built-in scene (did you mean 'slab'?)",
             "nosuch": f"nosuch: no such scene file or built-in scene (built-in scenes: {names})"}
    for arg, message in cases.items():
        with pytest.raises(UserError) as err:
            load_scene(arg)
        assert str(err.value) == message
    (tmp_path / "latin1.toml").write_bytes(b"[scene]\ndescription = \"caf\xe9\"\n")
    with pytest.raises(UserError, match=r"^latin1.toml: not a UTF-8 text file"):
        load_scene("latin1.toml")


def test_built_in_scenes(tmp_path, monkeypatch):
    assert resolve_scene_path("slab") == repo_root() / "assets" / "scenes" / "slab.toml"
    found = [(name, path.name) for name, _, path in builtin_scenes()]
    assert ("slab", "slab.toml") in found and found == sorted(found)
    monkeypatch.setattr("fissure.app.scene.load.scenes_dir", lambda: tmp_path)
    (tmp_path / "good.toml").write_text('[scene]\ndescription = "a good one"\n' + BASE.split("\n", 1)[1])
    (tmp_path / "broken.toml").write_text("[scene\n")
    (tmp_path / "typo.toml").write_text(BASE.replace("nu = 0.45", "nu = 0.45\nnu2 = 1"))
    assert [(n, d) for n, d, _ in builtin_scenes()] == [
        ("broken", "(unreadable: see `fissure check broken`)"), ("good", "a good one"), ("typo", "")]
    assert load_scene("good").name == "good"
    with pytest.raises(UserError) as err:  # a built-in's messages start with its name + .toml
        load_scene("typo")
    assert str(err.value) == "typo.toml: materials.slab.nu2 = 1: unknown key (did you mean 'nu'?)"


def test_overrides_precedence_file_then_preset_then_cli(load):
    spec = load(BASE)
    assert spec.default_preset == "quick"  # implied when a preset named quick exists
    assert (spec.frames, spec.render.res, spec.objects[0].cell_size, spec.preset) == (10, (160, 120), 0.05, "")
    preset = spec.with_overrides()
    assert (preset.frames, preset.render.res, preset.objects[0].cell_size, preset.preset) == (20, (64, 48), 0.1, "quick")
    assert preset.render.supersample == spec.render.supersample  # not in the preset: the file's value
    cli = spec.with_overrides(frames=30, res="32x16", seed=7)
    assert (cli.frames, cli.render.res, cli.seed, cli.objects[0].cell_size) == (30, (32, 16), 7, 0.1)
    assert spec.with_overrides(preset="", res=(48, 32)).render.res == (48, 32)
    assert spec.with_overrides(preset="").frames == 10
    for kwargs, message in [
        ({"preset": "qiuck"}, "--preset qiuck: no such preset in slab.toml (did you mean 'quick'?)"),
        ({"frames": 0}, "--frames 0: expected an integer >= 1"),
        ({"seed": -1}, "--seed -1: expected an integer >= 0"),
        ({"res": (8, 120)}, "--res 8x120: expected WxH with W, H >= 16, e.g. 640x480"),
    ]:
        with pytest.raises(UserError) as err:
            spec.with_overrides(**kwargs)
        assert str(err.value) == message
    assert spec.frames == 10  # with_overrides returns a new spec


def test_spec_is_frozen_and_to_dict_is_strict_json(load):
    spec = load(BASE)
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.frames = 3
    hash(spec)  # vectors are tuples; the dict fields are left out of the hash
    data = json.loads(json.dumps(spec.to_dict(), allow_nan=False))
    assert data["constraints"][1]["until"] is None  # inf: never released
    assert data["materials"]["slab"]["E"] == 1e8 and data["substeps_per_frame"] == 8
    assert data["objects"][0]["size"] == [1.0, 0.125, 0.5] and data["source"].endswith("slab.toml")


def test_parse_res():
    assert parse_res("160x120") == (160, 120) and parse_res(" 64X48 ") == (64, 48)
    for text, message in [("160by120", "--res 160by120: expected WxH, e.g. 640x480"),
                          ("8x8", "--res 8x8: expected WxH with W, H >= 16, e.g. 640x480")]:
        with pytest.raises(UserError) as err:
            parse_res(text)
        assert str(err.value) == message


def test_numbers_print_as_written():
    assert [format_number(x) for x in (1e8, 0.5, 5e-3, 2e6, 25.0, 1e-5, -1, 0.0625)] == [
        "1e8", "0.5", "0.005", "2e6", "25.0", "1e-5", "-1", "0.0625"]


def test_the_steak_camera_pulls_back_only_after_the_quick_preset_frames():
    """Its eye holds still through the quick preset's 0.28 s, then backs away along its view to
    twice its distance from the target by the full preset's last frame (1.92 s)."""
    from fissure.app.run.render_settings import render_settings

    camera = render_settings(load_scene("steak"))[0]
    assert camera.at(0.28) == camera.at(0.0) and camera.at(0.0).position == camera.position
    start, end = (np.subtract(c.position, c.target) for c in (camera.at(0.0), camera.at(1.92)))
    assert np.isclose(np.linalg.norm(end), 2.0 * np.linalg.norm(start), rtol=0.05)
    assert np.allclose(np.cross(start, end), 0.0, atol=1e-3)  # along its view
