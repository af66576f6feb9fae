"""`--set KEY=VALUE` (app.scene.overrides): a scene key changed on the command line is validated
like the file's own, wins over the preset, names itself when it is wrong, and is recorded."""
import json

import pytest
from helpers import ROOT, run_fissure

from fissure.app.errors import UserError
from fissure.app.scene.load import load_scene

TINY = ROOT / "tests" / "data" / "tiny.toml"


def test_a_setting_reaches_tables_entries_by_name_or_index_and_new_tables():
    spec = load_scene(TINY, ["materials.bar.strength=2e4", "objects.bar.cell_size=0.025", "constraints.1.velocity=[1.0, 0.0, 0.0]",
                             "render.surface=tets", "contact.pieces=true", 'scene.description="a pulled bar"'])
    assert spec.materials["bar"].strength == 2e4 and spec.objects[0].cell_size == 0.025
    assert spec.constraints[1].velocity == (1.0, 0.0, 0.0) and spec.constraints[1].name == "grip"
    assert spec.render.surface == "tets" and spec.contact.pieces and not load_scene(TINY).contact.pieces
    assert spec.description == "a pulled bar"
    assert spec.settings[0] == "materials.bar.strength=2e4"
    assert load_scene(TINY).materials["bar"].strength == 5e4  # the file itself is as it was


def test_a_setting_wins_over_the_preset_and_the_preset_still_sets_the_rest():
    """The quick slab's preset sets the cell (0.0625 m) and the image (160x120): a cell and an
    image set on the command line stay, the preset's frames still apply."""
    spec = load_scene("slab", ["objects.slab.cell_size=0.05", "render.res=[320, 240]"]).with_overrides(preset="quick")
    plain = load_scene("slab").with_overrides(preset="quick")
    assert spec.objects[0].cell_size == 0.05 and plain.objects[0].cell_size == 0.0625
    assert spec.render.res == (320, 240) and plain.render.res == (160, 120)
    assert spec.frames == plain.frames


@pytest.mark.parametrize("setting, message", [
    ("objects.slabx.cell_size=0.02", "--set objects.slabx.cell_size=0.02: objects has no entry 'slabx' (it has 0 (slab))"),
    ("objects.slab=3", "--set objects.slab=3: objects is an array of tables: name an entry (by its name or its index "
                       "from 0) and a key in it"),
    ("solver", "--set solver: expected KEY=VALUE with a dotted scene key, e.g. materials.steak.strength=2e8"),
    ("solver.cg_tol=", "--set solver.cg_tol=: no value after '='"),
    ("scene.dt.x=1", "--set scene.dt.x=1: scene.dt is a value, not a table"),
    ("objects.0.cell_size=[1", '--set objects.0.cell_size=[1: [1 is not a TOML value (a number, true/false, "text" '
                               "or [an, array])"),
    ("materials.slab.strenth=1", "slab.toml with --set: materials.slab.strenth = 1: unknown key (did you mean "
                                 "'strength'?)"),
    ("materials.slab.strength=-1", "slab.toml with --set: materials.slab.strength = -1: must be > 0"),
])
def test_a_bad_setting_is_one_line_naming_it(setting, message):
    with pytest.raises(UserError) as err:
        load_scene("slab", [setting])
    assert str(err.value) == message


def test_check_and_run_take_settings_and_a_run_records_them(tmp_path):
    done = run_fissure("check", TINY, "--set", "materials.bar.strength=abc")
    assert done.returncode == 2 and done.stdout == "" and "Traceback" not in done.stderr
    assert done.stderr == ("fissure: error: tests/data/tiny.toml with --set: materials.bar.strength = \"abc\": "
                           "expected a number > 0\n").replace("tests/data/tiny.toml", str(TINY))
    out = tmp_path / "run"
    done = run_fissure("run", TINY, "--out", out, "--frames", "1", "--quiet", "--set", "materials.bar.strength=2e4",
                       "--set", "render.res=[32, 24]")
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["settings"] == ["materials.bar.strength=2e4", "render.res=[32, 24]"]
    from fissure.render.imageio import read_png

    assert read_png(out / "frames" / "0000.png").shape[:2] == (24, 32)
