"""`fissure sweep` (app/sweep.py): the variants of seeds x values, each a run folder byte for byte
that of the same `fissure run`, a table and a contact sheet; locally and on a real local Ray."""
import csv
import json
from pathlib import Path

import pytest

import fissure
from fissure.app import sweep
from fissure.app.cli.main import main
from fissure.app.errors import UserError

pytestmark = pytest.mark.xdist_group("test_sweep")  # its module fixtures are built in one worker
ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "data" / "tiny.toml"
STRENGTHS = "materials.bar.strength=4e4,6e4"


def test_seeds_and_values_are_read_as_documented():
    assert sweep.parse_seeds("1:4") == [1, 2, 3, 4]
    assert sweep.parse_seeds("7, 3,7") == [7, 3]
    assert sweep.parse_seeds(None) == [None]
    for bad in ("4:1", "a", "1:", "1-4"):
        with pytest.raises(UserError, match=f"--seeds {bad}: "):
            sweep.parse_seeds(bad)
    assert sweep.split_values("objects.bar.center=[0, 0.2, 0],[0, 0.3, 0]") == (
        "objects.bar.center", ["[0, 0.2, 0]", "[0, 0.3, 0]"])
    assert sweep.split_values('scene.description="a, b",c') == ("scene.description", ['"a, b"', "c"])
    with pytest.raises(UserError, match="an empty value between commas"):
        sweep.split_values("materials.bar.strength=1,,2")


def test_the_variants_are_every_combination_and_each_is_validated(tmp_path, capsys):
    spec, variants = sweep.plan(sweep.SweepSpec(str(TINY)), "1:2",
                                [STRENGTHS, "materials.bar.nu=0.25", "materials.bar.E=1e6,2e6,3e6"])
    assert spec.settings == ("materials.bar.nu=0.25",)  # one value: every variant's
    assert len(variants) == 2 * 2 * 3
    assert variants[0].settings == ("materials.bar.strength=4e4", "materials.bar.E=1e6")
    assert variants[-1].seed == 2 and variants[-1].label() == "v011 seed 2, strength=6e4, E=3e6"
    out = tmp_path / "sweep"
    status = main(["sweep", str(TINY), "--set", "materials.bar.strength=4e4,-1", "--out", str(out)])
    assert status == 2 and not out.exists()
    assert "materials.bar.strength = -1: " in capsys.readouterr().err
    assert main(["sweep", str(TINY), "--set", "materials.bar.E=1", "--set", "materials.bar.E=2"]) == 2
    assert "a key given twice" in capsys.readouterr().err
    assert main(["sweep", str(TINY), "--frame", "3", "--out", str(out)]) == 2
    assert capsys.readouterr().err.strip() == "fissure: error: --frame 3: the runs have frames 0..2"
    assert main(["sweep", str(TINY), "--workers", "0", "--out", str(out)]) == 2
    assert "--workers 0: expected a positive integer" in capsys.readouterr().err
    assert not out.exists()


def test_without_ray_the_flag_is_one_line(tmp_path, monkeypatch, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    out = tmp_path / "sweep"
    assert main(["sweep", str(TINY), "--ray", "local", "--out", str(out), "--quiet"]) == 2
    assert capsys.readouterr().err.strip() == "fissure: error: --ray: Ray is not installed (pip install 'fissure[ray]')"
    assert not out.exists()


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "local"
    status = main(["sweep", str(TINY), "--seeds", "5", "--set", STRENGTHS, "--out", str(out), "--workers", "2",
                   "--precision", "f64", "--quiet"])
    assert status == 0
    return out


def test_a_sweep_writes_each_variant_a_table_and_a_contact_sheet(local_sweep, tmp_path):
    rows = list(csv.DictReader((local_sweep / "sweep.csv").open()))
    assert [(r["variant"], r["seed"], r["materials.bar.strength"], r["status"]) for r in rows] == [
        ("v000", "5", "4e4", "complete"), ("v001", "5", "6e4", "complete")]
    for row in rows:
        summary = json.loads((local_sweep / row["variant"] / "summary.json").read_text())
        assert int(row["fragments"]) == summary["fragments"] and int(row["broken_edges"]) == summary["broken_edges"]
        assert summary["seed"] == 5
    table = json.loads((local_sweep / "sweep.json").read_text())
    assert table["variants"][1]["command"].startswith(f"fissure run {TINY} --out {local_sweep / 'v001'}")
    from fissure.render.imageio import read_png

    assert read_png(local_sweep / "contact_sheet.png").shape == (240, 640, 3)  # two 64x48 frames, enlarged
    # the variant is the run by hand: the same files, byte for byte (other threads, same bytes)
    by_hand = fissure.run(TINY, tmp_path / "by_hand", precision="f64", seed=5, set={"materials.bar.strength": 6e4})
    variant = fissure.open_run(local_sweep / "v001")
    for a, b in zip(by_hand.fragment_files + by_hand.frames, variant.fragment_files + variant.frames, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name


def test_the_api_sweeps_as_the_command_line(local_sweep, tmp_path):
    with pytest.raises(UserError, match="holds a sweep already"):
        fissure.sweep(TINY, local_sweep, seeds="5", set={"materials.bar.strength": ["4e4", 6e4]})
    spec, variants = sweep.plan(sweep.SweepSpec(str(TINY)), "5", sweep.setting_texts({"materials.bar.strength": [4e4, 6e4]}))
    assert [v.settings for v in variants] == [("materials.bar.strength=40000.0",), ("materials.bar.strength=60000.0",)]


def test_a_second_sweep_into_the_folder_needs_force(local_sweep, capsys):
    assert main(["sweep", str(TINY), "--out", str(local_sweep), "--quiet"]) == 2
    assert "holds a sweep already; --force replaces it" in capsys.readouterr().err


@pytest.mark.slow
def test_ray_runs_the_same_variants_byte_for_byte(local_sweep, tmp_path):
    """A real local Ray instance with two workers (needs pip install 'fissure[ray]')."""
    pytest.importorskip("ray")
    out = tmp_path / "ray"
    status = main(["sweep", str(TINY), "--seeds", "5", "--set", STRENGTHS, "--out", str(out), "--ray", "local",
                   "--workers", "2", "--precision", "f64", "--quiet"])
    assert status == 0
    assert json.loads((out / "sweep.json").read_text())["ray"] == "local"
    for name in ("v000", "v001"):
        here, there = fissure.open_run(local_sweep / name), fissure.open_run(out / name)
        assert len(there.frames) == 3
        for a, b in zip(here.fragment_files + here.frames, there.fragment_files + there.frames, strict=True):
            assert a.read_bytes() == b.read_bytes(), f"{name}/{a.name}"


@pytest.mark.slow
def test_ray_renders_a_run_as_it_was_rendered(local_sweep, tmp_path, capsys):
    """`fissure render DIR --ray local`: the frames are the run's own, byte for byte."""
    pytest.importorskip("ray")
    run = local_sweep / "v000"
    status = main(["render", str(run), "--out", str(tmp_path / "again"), "--ray", "local", "--workers", "2",
                   "--precision", "f64", "--quiet"])
    assert status == 0, capsys.readouterr().err
    again = sorted((tmp_path / "again" / "frames").glob("*.png"))
    assert [p.name for p in again] == [p.name for p in fissure.open_run(run).frames]
    for a, b in zip(fissure.open_run(run).frames, again):
        assert a.read_bytes() == b.read_bytes(), a.name
    assert main(["render", str(run), "--workers", "2", "--quiet"]) == 2
    assert "--workers 2: expected a positive integer, with --ray" in capsys.readouterr().err
