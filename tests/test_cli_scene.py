"""`fissure check` and `fissure scenes` as a user runs them: exit 0 with a summary, or exit 2 with
one line on stderr and no traceback."""
import subprocess
import sys

import pytest
from helpers import ROOT, run_fissure

BAD_SCENES = {
    "malformed": ("[scene\n", "bad.toml: invalid TOML at line 1, column 7: Expected ']' at the end of a table declaration"),
    "unknown key": ("[scene]\nframs = 3\n", "bad.toml: scene.frams = 3: unknown key (did you mean 'frames'?)"),
    "out of range": ("[scene]\nfps = -25\n", "bad.toml: scene.fps = -25: must be > 0"),
    "missing material": ("[scene]\nfps = 25\n", "bad.toml: materials: missing (expected at least one [materials.NAME] table)"),
}


def assert_one_line_error(result, message):
    assert result.returncode == 2
    assert result.stdout == ""
    assert "Traceback" not in result.stderr
    assert result.stderr == f"fissure: error: {message}\n"


def test_check_slab_prints_a_summary():
    result = run_fissure("check", "slab")
    assert result.returncode == 0, result.stderr
    out = result.stdout
    for expected in ("preset       quick", "24 frames at 25.0 fps", "dt = 0.005 s, 8 substeps per frame",
                     "material     slab: stable_neohookean, E = 1e8 Pa, nu = 0.45",
                     "object       slab: box 1.0 x 0.125 x 0.5 m, cell 0.0625 m",
                     "constraint   hinge: fixed", "constraint   grip: kinematic", "render       160x120",
                     "ok: slab is a valid scene"):
        assert expected in out
    full = run_fissure("check", str(ROOT / "assets" / "scenes" / "slab.toml"), "--preset", "full")
    assert full.returncode == 0 and "96 frames" in full.stdout and "1280x720" in full.stdout


@pytest.mark.parametrize("kind", BAD_SCENES)
def test_check_bad_scene_is_one_line_exit_2(tmp_path, kind):
    text, message = BAD_SCENES[kind]
    (tmp_path / "bad.toml").write_text(text)
    assert_one_line_error(run_fissure("check", "bad.toml", cwd=tmp_path), message)


def test_check_bad_arguments_are_one_line_exit_2(tmp_path):
    from fissure.app.scene.load import builtin_scenes

    names = ", ".join(name for name, _, _ in builtin_scenes())
    assert_one_line_error(run_fissure("check", "nosuch.toml", cwd=tmp_path),
                          f"nosuch.toml: no such scene file (built-in scenes: {names})")
    assert_one_line_error(run_fissure("check", "slab", "--preset", "fast"),
                          "--preset fast: no such preset in slab.toml (have: quick, full)")
    assert_one_line_error(run_fissure("check"), "check: the following arguments are required: FILE_OR_NAME")


def test_check_prints_a_turning_constraint_and_refuses_a_turn_on_a_fixed_one(tmp_path):
    """The twisted tube's grip is shown with its turn; a fixed constraint given one is an error
    naming the key (exit 2, one line)."""
    result = run_fissure("check", "tube")
    assert result.returncode == 0, result.stderr
    assert ("constraint   twist: kinematic, region (0.25, 0.1, -0.2) .. (0.4, 0.5, 0.2), velocity (0.1, 0.0, 0.0) m/s, "
            "turning at (4.0, 0.0, 0.0) rad/s about (0.3, 0.3, 0.0), never released") in result.stdout
    text = (ROOT / "assets" / "scenes" / "tube.toml").read_text()
    held = 'type = "fixed"\n'
    assert text.count(held) == 1
    (tmp_path / "bad.toml").write_text(text.replace(held, held + "angular_velocity = [1.0, 0.0, 0.0]\n"))
    assert_one_line_error(run_fissure("check", "bad.toml", cwd=tmp_path),
                          'bad.toml: constraints[0].angular_velocity = [1.0, 0.0, 0.0]: only for type = "kinematic" '
                          '(this constraint is "fixed")')


def test_scenes_lists_the_built_ins():
    result = run_fissure("scenes")
    assert result.returncode == 0 and result.stderr == ""
    rows = dict(line.split("  ", 1) for line in result.stdout.splitlines())
    assert "slab" in rows and "hinged" in rows["slab"]
    assert all(run_fissure("check", name).returncode == 0 for name in rows)


def test_check_does_not_import_taichi():
    """`fissure check` stays fast: validating a scene needs no kernels."""
    code = "import sys, fissure.app.cli.main; rc = fissure.app.cli.main.main(['check', 'slab']); assert 'taichi' not in sys.modules; sys.exit(rc)"
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
