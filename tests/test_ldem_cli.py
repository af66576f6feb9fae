"""`fissure ldem`: outputs of a single run and of a sweep, precision agreement, one-line errors."""
import json
import math

import pytest
from helpers import run_fissure

pytestmark = pytest.mark.xdist_group("test_ldem_cli")  # its module fixtures are built in one worker

SUMMARY_KEYS = ("test", "size_mm", "lc_mm", "seed", "modules", "dof", "bars", "dt", "steps", "wall_s",
                "sigma_u_MPa", "eps_u", "eps_c", "EK_peak", "ES_peak", "UD_peak")


@pytest.fixture(scope="module")
def single_runs(tmp_path_factory):
    out = {}
    for precision in ("f32", "f64"):
        d = tmp_path_factory.mktemp(f"t50_{precision}")
        r = run_fissure("ldem", "tension", "--size", "50", "--seed", "1", "--out", d, "--quiet",
                        "--precision", precision)
        out[precision] = (r, d)
    d = tmp_path_factory.mktemp("t50_post_peak")
    out["post_peak"] = (run_fissure("ldem", "tension", "--size", "50", "--seed", "1", "--out", d, "--quiet",
                                    "--post-peak", "1.2"), d)
    return out


def test_single_tension_run_writes_its_summary_curve_and_picture(single_runs):
    r, d = single_runs["f32"]
    assert r.returncode == 0, r.stderr
    s = json.loads((d / "summary.json").read_text())
    for key in SUMMARY_KEYS:
        assert key in s, key
    assert s["test"] == "tension" and s["size_mm"] == 50 and s["seed"] == 1 and s["lc_mm"] == 1.5
    assert s["modules"] == [10, 10, 1] and s["dof"] == 1026 and s["bars"] == 1541
    assert s["dt"] < s["dt_critical"] < s["dt_cfl_eq12"]
    # a failed specimen: peak, then the stress falls under 2% of it after a larger strain
    assert 5 < s["sigma_u_MPa"] < 30
    assert 0 < s["eps_u"] < s["eps_c"]
    assert s["ES_peak"] > s["UD_peak"] > 0 and s["EK_peak"] >= 0
    assert s["balance_error"] < 0.02
    rows = (d / "curve.csv").read_text().splitlines()
    assert rows[0].startswith("t_s,nominal,stress_MPa") and len(rows) > 100
    assert max(float(row.split(",")[2]) for row in rows[1:]) == pytest.approx(s["sigma_u_MPa"], rel=1e-6)
    for name in ("curve.png", "damage.png"):
        assert (d / name).stat().st_size > 1000


def test_f32_and_f64_runs_agree(single_runs):
    a = json.loads((single_runs["f32"][1] / "summary.json").read_text())
    b = json.loads((single_runs["f64"][1] / "summary.json").read_text())
    assert b["precision"] == "f64" and a["precision"] == "f32"
    for key in ("sigma_u_MPa", "eps_u", "ES_peak", "UD_peak"):
        assert a[key] == pytest.approx(b[key], rel=2e-3), key


def test_post_peak_stops_the_run_at_that_multiple_of_the_peak_strain(single_runs):
    """--post-peak 1.2 stops the plate at 1.2 eps_u, before the load drop the default waits for;
    the curve up to there is the same run's."""
    r, d = single_runs["post_peak"]
    assert r.returncode == 0, r.stderr
    cut = json.loads((d / "summary.json").read_text())
    full = json.loads((single_runs["f32"][1] / "summary.json").read_text())
    assert cut["stop_reason"] == "strain 1.2 x strain at peak" and full["stop_reason"].startswith("load under")
    assert cut["steps"] < full["steps"]
    assert cut["post_peak_factor"] == 1.2 and full["post_peak_factor"] is None
    assert cut["sigma_u_MPa"] == full["sigma_u_MPa"] and cut["eps_u"] == full["eps_u"]


def test_sweep_writes_table_exponents_and_seeds(tmp_path):
    r = run_fissure("ldem", "sweep", "tension", "--sizes", "50", "75", "--fields", "2", "--seed", "1",
                    "--out", tmp_path, "--quiet")
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "sweep.json").read_text())
    for key in ("d_sigma", "d_eps", "d_G", "d_sum", "sigma_u_star", "eps_u_star", "G_f_star"):
        assert math.isfinite(doc[key]), key
    assert doc["d_sum"] == pytest.approx(doc["d_sigma"] + doc["d_eps"] + doc["d_G"])
    assert [row["size_mm"] for row in doc["sizes"]] == [50, 75]
    for row in doc["sizes"]:
        assert row["fields"] == 2 and row["seeds"] == [1, 2]
        assert row["sigma_u_MPa"]["sd"] >= 0 and row["sigma_u_MPa"]["mean"] > 0
    assert len(doc["runs"]) == 4 and len(doc["paper_table5"]) == 2
    assert "d_sigma" in r.stdout and "Table 5" in r.stdout
    for name in ("runs.csv", "table.csv", "curves.png", "fits.png"):
        assert (tmp_path / name).stat().st_size > 100


@pytest.mark.parametrize("args", [
    ("ldem", "tension", "--size", "52"),
    ("ldem", "tension", "--size", "50", "--lc", "-1"),
    ("ldem", "bending", "--size", "huge"),
    ("ldem", "tension", "--size", "50", "--dt-safety", "1.5"),
    ("ldem", "sweep", "tension", "--sizes", "50", "--fields", "2"),
    ("ldem", "sweep", "compression", "--fields", "0"),
    ("ldem", "tension", "--size", "50", "--seed", "-1"),
    ("ldem", "sweep", "torsion"),
    ("ldem", "bending", "--size", "small", "--post-peak", "1"),
    ("ldem", "bending", "--size", "small", "--post-peak", "tail"),
])
def test_bad_arguments_exit_2_with_one_line(args, tmp_path):
    out = tmp_path / "out"
    r = run_fissure(*args, "--out", out)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fissure: error:") and "Traceback" not in r.stderr
    assert not out.exists()


def test_an_earlier_result_or_a_folder_it_cannot_write_is_refused_before_the_simulation(tmp_path):
    earlier = tmp_path / "earlier"
    earlier.mkdir()
    (earlier / "summary.json").write_text("mine")
    (tmp_path / "afile").write_text("mine")
    for out, message in ((earlier, f"--out {earlier} holds an earlier result (summary.json); --force replaces it, "
                                   "or choose another --out"),
                         (tmp_path / "afile" / "below", f"--out {tmp_path / 'afile' / 'below'}: {tmp_path / 'afile'} "
                                                        "is a file, expected a folder")):
        r = run_fissure("ldem", "tension", "--size", "50", "--out", out, "--quiet")
        assert r.returncode == 2 and r.stderr == f"fissure: error: {message}\n", r.stderr
    assert (earlier / "summary.json").read_text() == "mine"


@pytest.mark.slow
def test_a_sweep_on_ray_gives_the_local_sweeps_results(tmp_path):
    """A real local Ray instance with two workers (needs pip install 'fissure[ray]')."""
    pytest.importorskip("ray")
    args = ("ldem", "sweep", "tension", "--sizes", "50", "75", "--fields", "2", "--seed", "1", "--quiet")
    local = run_fissure(*args, "--workers", "2", "--out", tmp_path / "local")
    on_ray = run_fissure(*args, "--workers", "2", "--ray", "local", "--out", tmp_path / "ray")
    assert local.returncode == 0 and on_ray.returncode == 0, on_ray.stderr
    a, b = (json.loads((tmp_path / name / "sweep.json").read_text()) for name in ("local", "ray"))
    assert b["config"]["ray"] == "local"
    for run_a, run_b in zip(a["runs"], b["runs"], strict=True):
        assert (run_a["size"], run_a["seed"]) == (run_b["size"], run_b["seed"])
        for key in ("sigma_u_MPa", "eps_u", "G_f"):
            assert run_a[key] == run_b[key], key
