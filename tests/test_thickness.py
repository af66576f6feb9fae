"""The thinnest part of a mesh in cells (sim.model.thickness), what `fissure check` and `run` warn
by when linear tets would lock in bending (docs/physics.md#locking)."""
import numpy as np
import pytest
from helpers import run_fissure

from fissure.sim.model.mesh import box_bcc, merge
from fissure.sim.model.thickness import thinnest_part


@pytest.mark.parametrize("cells", [2, 3, 5])
def test_a_plate_is_as_many_cells_thick_as_it_was_meshed_with(cells):
    cell = 0.1 / cells
    mesh = box_bcc((0.6, 0.1, 0.3), (0.0, 0.0, 0.0), cell, 0.15, seed=1)
    thin = thinnest_part(mesh.X, mesh.T, cell)
    assert thin.thickness == pytest.approx(0.1, rel=1e-9) and thin.cells == pytest.approx(cells, rel=1e-9)
    assert abs(thin.where[1]) == pytest.approx(0.05)  # measured from the top or the bottom face


def test_a_gap_between_two_blocks_is_not_a_thin_part_and_a_thick_block_is_thick():
    """Two 4-cell blocks a cell apart: the faces across the gap face each other but lie in front
    of each other, so the thinnest part is a block (4 cells), not the gap; a block thicker than
    the probe's reach is infinitely thick."""
    cell = 0.025
    a = box_bcc((0.1, 0.3, 0.3), (-0.0625, 0.0, 0.0), cell, 0.0, seed=0)
    b = box_bcc((0.1, 0.3, 0.3), (0.0625, 0.0, 0.0), cell, 0.0, seed=0)
    both = merge([a, b])
    thin = thinnest_part(both.X, both.T, cell)
    assert thin.cells == pytest.approx(4.0, rel=1e-9)
    block = box_bcc((0.3, 0.3, 0.3), (0.0, 0.0, 0.0), cell, 0.15, seed=0)
    assert thinnest_part(block.X, block.T, cell).thickness == np.inf


def test_the_tube_s_wall_is_its_thinnest_part():
    """The tube scene's wall is 3 cm (radius 0.1 m, inner radius 0.07 m): meshed with 1.5 cm cells
    it is measured across within a third of a cell (the mesh's faces cut the wall's rims at the
    tube's ends; its golden preset's 4.2 cm cells make a wall thinner than a cell, as thin as
    1.5 cm in places)."""
    import dataclasses

    from fissure.app.build.inputs import build_parts
    from fissure.app.scene.load import load_scene

    spec = load_scene("tube").with_overrides(preset="golden")
    spec = dataclasses.replace(spec, objects=[dataclasses.replace(spec.objects[0], cell_size=0.015)])
    (tube,) = build_parts(spec)
    assert abs(tube.thinnest.thickness - 0.03) < 0.35 * 0.015, tube.thinnest
    radius = np.linalg.norm(tube.thinnest.where[[1, 2]] - [0.3, 0.0])
    assert 0.065 < radius < 0.105  # measured from the inner or the outer wall


def test_check_and_run_say_how_many_cells_the_thinnest_part_has_and_warn_below_four(tmp_path):
    """The 2-cell tiny bar: `check` gives its cells on the mesh line and warns once; at a quarter of
    the cell (8 cells) nothing is said; a scene with a finer preset names it."""
    from helpers import ROOT

    done = run_fissure("check", ROOT / "tests" / "data" / "tiny.toml")
    assert done.returncode == 0, done.stderr
    assert "2.0 cells through its thinnest part (0.1 m)" in done.stdout
    (warning,) = done.stderr.splitlines()
    assert warning.startswith("fissure: warning: objects[0] (bar): 2.0 cells through its thinnest part (0.1 m, at (")
    assert "docs/physics.md#locking" in warning and warning.endswith("a smaller cell_size bends as it should")
    # the quick slab (2 cells through) is told which of its presets has enough: full, 0.0215 m cells
    done = run_fissure("check", "slab")
    assert done.returncode == 0 and done.stderr.rstrip().endswith("its full preset has about 6"), done.stderr
    fine = tmp_path / "fine.toml"
    fine.write_text((ROOT / "tests" / "data" / "tiny.toml").read_text().replace("cell_size = 0.05", "cell_size = 0.0125"))
    done = run_fissure("check", fine)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    assert "8.0 cells through its thinnest part (0.1 m)" in done.stdout
