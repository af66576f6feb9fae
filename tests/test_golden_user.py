"""Golden tests of a user's own scene (app/golden.py, `fissure golden make|check`): the recipe
makes the same frames again, a real change fails with a difference image and exit status 1, a
changed scene file is said rather than compared."""
import json
import shutil
from pathlib import Path

import pytest

import fissure
from fissure.app.cli.main import main

pytestmark = pytest.mark.xdist_group("test_golden_user")  # its module fixtures are built in one worker
ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "data" / "tiny.toml"


@pytest.fixture(scope="module")
def golden(tmp_path_factory):
    """A golden test of a copy of the tiny bar (frames 0 and 2), next to its scene as in a repository."""
    repo = tmp_path_factory.mktemp("repo")
    shutil.copy(TINY, repo / "bar.toml")
    folder = repo / "tests" / "golden" / "bar"
    recipe = fissure.make_golden(repo / "bar.toml", folder, keep="0,2", precision="f64",
                                 set={"materials.bar.strength": 4e4})
    return folder, recipe


def test_the_recipe_makes_the_same_frames_again(golden, tmp_path):
    folder, recipe = golden
    assert sorted(p.name for p in folder.iterdir()) == ["0000.png", "0002.png", "golden.json", "manifest.json"]
    assert recipe.scene == "../../../bar.toml" and recipe.keep == [0, 2]
    assert recipe.settings == ["materials.bar.strength=40000.0"] and recipe.precision == "f64"
    report = fissure.assert_golden(folder)
    assert [f.frame for f in report.frames] == [0, 2]
    assert all("sha256 matches" in f.reason for f in report.frames)


def test_a_real_change_fails_with_a_difference_image(golden, tmp_path, capsys):
    folder, _ = golden
    changed = tmp_path / "changed"
    shutil.copytree(folder, changed)
    recipe = json.loads((changed / "golden.json").read_text())
    recipe["scene"] = str(folder.parents[2] / "bar.toml")  # (an absolute path: the copy is elsewhere)
    recipe["settings"] = ["materials.bar.strength=20000.0"]  # the run differs from the frames kept
    (changed / "golden.json").write_text(json.dumps(recipe))
    diff = tmp_path / "diff"
    status = main(["golden", "check", str(changed), "--diff", str(diff), "--quiet"])
    out, err = capsys.readouterr()
    assert status == 1
    lines = out.splitlines()
    assert lines[0].startswith("frame 0: ok")  # the rest state is the same
    assert lines[1].startswith("frame 2: FAILED: frame 2 vs golden") and "sha256 differs" in lines[1]
    assert (diff / "0002.diff.png").is_file()
    assert err.splitlines()[-1] == f"fissure: golden check {changed}: 1 of 2 frames differ"
    with pytest.raises(AssertionError, match="frame 2: FAILED"):
        fissure.assert_golden(changed, diff_dir=tmp_path / "diff2")


def test_a_changed_scene_file_is_said_not_compared(golden, tmp_path):
    folder, _ = golden
    repo = tmp_path / "repo"
    shutil.copytree(folder.parents[2], repo)
    scene = repo / "bar.toml"
    scene.write_text(scene.read_text().replace("seed = 3", "seed = 4"))
    report = fissure.check_golden(repo / "tests" / "golden" / "bar")
    assert not report.passed
    assert all("bar.toml has changed since the golden was made" in f.reason for f in report.frames)


def test_bad_input_is_one_line(golden, tmp_path, capsys):
    folder, _ = golden
    assert main(["golden", "check", str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip() == (f"fissure: error: {tmp_path}: not a golden test folder (no golden.json; "
                                               "`fissure golden make` writes one)")
    assert main(["golden", "make", str(TINY), "--out", str(folder), "--quiet"]) == 2
    assert "holds a golden test already; --force replaces it" in capsys.readouterr().err
    assert main(["golden", "make", str(TINY), "--out", str(tmp_path / "g"), "--keep", "0,9", "--quiet"]) == 2
    assert capsys.readouterr().err.strip() == "fissure: error: --keep 0,9: the run has frames 0..2"
    assert main(["golden", "make", str(TINY), "--out", str(tmp_path / "g"), "--keep", "a", "--quiet"]) == 2
    assert "expected frame numbers separated by commas" in capsys.readouterr().err
    assert not (tmp_path / "g").exists()
