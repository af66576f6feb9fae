"""The pole-grid random field (sim.model.random_field.pole_field, `--field-method poles`): the
LDEM group's construction, Weibull values at poles spaced Lc interpolated trilinearly. Its mean,
its per-bar CV as a function of where a bar lies between poles (so of Lc against the module), its
correlation, and its refusal below 0.3 of the module."""
import numpy as np
import pytest

from fissure.sim.model.random_field import pole_weights, weibull_field

MEAN, CV = 120.0, 0.4


def _ensemble(points, lc, seeds=400):
    return np.stack([weibull_field(points, MEAN, cv=CV, corr_length=lc, seed=s, method="poles", spacing=0.005)
                     for s in range(seeds)])


def test_the_mean_is_the_weibull_mean_and_a_point_s_cv_shrinks_with_its_squared_weights():
    """A point on a pole keeps the full CV; one mid-cell has 8 equal weights, CV / sqrt(8); a
    point's CV is CV sqrt(sum w^2) in general, here for points scattered through the grid
    (averaged over a cell, (2/3)^(3/2) = 0.544 of the CV: about 0.22 for CV 0.4)."""
    lc = 0.01
    rng = np.random.default_rng(0)
    points = np.vstack([[0.0, 0.0, 0.0], [0.02, 0.01, 0.03], [0.005, 0.005, 0.005], [0.015, 0.025, 0.035],
                        rng.uniform(0.0, 0.04, size=(200, 3))])
    values = _ensemble(points, lc, seeds=2000)
    _ids, w, _shape = pole_weights(points, lc)
    expected = CV * np.sqrt((w * w).sum(axis=1))
    cv = values.std(axis=0) / values.mean(axis=0)
    assert abs(values.mean() / MEAN - 1.0) < 0.01
    assert np.allclose(expected[:4], [CV, CV, CV / np.sqrt(8), CV / np.sqrt(8)])
    assert np.abs(cv / expected - 1.0).max() < 0.12  # 2000 fields: the sample CV's own scatter
    assert abs(cv[4:].mean() / CV - (2 / 3) ** 1.5) < 0.05


def test_two_points_are_correlated_through_the_poles_they_share_and_not_beyond_two_lc():
    lc = 0.01
    points = np.array([[0.012, 0.013, 0.011], [0.017, 0.016, 0.018], [0.012, 0.013, 0.035], [0.0, 0.0, 0.0]])
    values = _ensemble(points, lc, seeds=3000)
    ids, w, _shape = pole_weights(points, lc)

    def shared(a, b):  # sum over common poles of w_a w_b, over the norms
        wa = dict(zip(ids[a], w[a]))
        wb = dict(zip(ids[b], w[b]))
        return sum(wa[k] * wb[k] for k in wa.keys() & wb.keys()) / np.sqrt((w[a] ** 2).sum() * (w[b] ** 2).sum())
    rho = np.corrcoef(values.T)
    assert abs(rho[0, 1] - shared(0, 1)) < 0.05 and shared(0, 1) > 0.15  # one cell, other corners weighed
    assert shared(0, 2) == 0.0 and abs(rho[0, 2]) < 0.06  # 2.4 Lc apart along z: no pole in common


def test_a_pole_spacing_under_0_3_of_the_module_is_refused():
    """(Lc = 1.5 mm at the 5 mm module is the smallest allowed)"""
    points = np.random.default_rng(1).uniform(0.0, 0.05, size=(50, 3))
    with pytest.raises(ValueError, match="at least 0.3 of the module"):
        weibull_field(points, MEAN, cv=CV, corr_length=0.0014, seed=0, method="poles", spacing=0.005)
    assert weibull_field(points, MEAN, cv=CV, corr_length=0.0015, seed=0, method="poles", spacing=0.005).shape == (50,)
