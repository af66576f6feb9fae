"""sim.model.random_field: Weibull law of Kosteski et al. 2024 Table 1 / eq. 17, translation fields, correlation."""
import math

import numpy as np
import pytest

from fissure.sim.model import random_field as rf


def weibull_mean_cv(beta, gamma):
    """Kosteski et al. 2024 Table 1, written out independently of the module."""
    g1, g2 = math.gamma(1 + 1 / gamma), math.gamma(1 + 2 / gamma)
    return beta * g1, math.sqrt(g2 - g1 * g1) / g1


@pytest.mark.parametrize("mean,cv", [(1300.0, 0.4), (1.0, 1.0), (5.0, 0.1), (2.0, 2.5)])
def test_scale_shape_reproduce_table1_mean_and_cv(mean, cv):
    beta, gamma = rf.weibull_scale_shape(mean, cv)
    m, c = weibull_mean_cv(beta, gamma)
    assert m == pytest.approx(mean, rel=1e-9)
    assert c == pytest.approx(cv, rel=1e-7)


def test_cv_one_is_the_exponential_law():
    beta, gamma = rf.weibull_scale_shape(3.0, 1.0)
    assert gamma == pytest.approx(1.0, rel=1e-7)
    assert beta == pytest.approx(3.0, rel=1e-7)


def test_eq17_inverts_the_weibull_cdf():
    u = np.linspace(0.0, 0.999999, 1001)
    beta, gamma = 1461.9, 2.7
    x = rf.weibull_from_uniform(u, beta, gamma)
    assert np.allclose(1.0 - np.exp(-((x / beta) ** gamma)), u, atol=1e-12)
    assert np.all(np.diff(x) > 0)


def test_independent_bars_have_the_mean_and_cv_within_3_percent():
    pts = np.random.default_rng(5).random((100_000, 3))
    x = rf.weibull_field(pts, 1300.0, cv=0.4, corr_length=0.0, seed=11)
    assert x.mean() == pytest.approx(1300.0, rel=0.03)
    assert x.std() / x.mean() == pytest.approx(0.4, rel=0.03)
    # and the whole law, not just two moments: Kolmogorov distance to the Weibull CDF
    beta, gamma = rf.weibull_scale_shape(1300.0, 0.4)
    xs = np.sort(x)
    cdf = 1.0 - np.exp(-((xs / beta) ** gamma))
    assert np.max(np.abs(cdf - np.arange(1, len(xs) + 1) / len(xs))) < 0.01


def test_shape_parameter_gives_the_same_law_as_its_cv():
    beta, gamma = rf.weibull_scale_shape(1300.0, 0.4)
    pts = np.zeros((10, 3))
    a = rf.weibull_field(pts, 1300.0, cv=0.4, seed=3)
    b = rf.weibull_field(pts, 1300.0, shape=gamma, seed=3)
    assert np.allclose(a, b, rtol=1e-9)


@pytest.mark.parametrize("method", ["fft", "spectral"])
def test_correlation_follows_squared_exponential(method):
    lc, h = 0.01, 0.001
    line = np.zeros((3000, 3))
    line[:, 0] = np.arange(3000) * h
    lags = (5, 10, 20)
    acc = {lag: [] for lag in lags}
    for seed in range(16):
        g = rf.gaussian_field(line, lc, seed, method=method)
        for lag in lags:
            acc[lag].append(np.mean(g[:-lag] * g[lag:]))
    for lag in lags:
        assert np.mean(acc[lag]) == pytest.approx(math.exp(-((lag * h / lc) ** 2)), abs=0.04)


def test_correlated_weibull_keeps_the_marginal_per_point():
    # a 2-D domain of 60 x 60 correlation lengths: the spatial sample approaches the per-point law
    lc = 0.01
    xy = np.stack(np.meshgrid(np.arange(240), np.arange(240), indexing="ij"), -1).reshape(-1, 2) * (lc / 4)
    pts = np.column_stack([xy, np.zeros(len(xy))])
    x = rf.weibull_field(pts, 1300.0, cv=0.4, corr_length=lc, seed=2)
    assert x.mean() == pytest.approx(1300.0, rel=0.03)
    assert x.std() / x.mean() == pytest.approx(0.4, rel=0.05)
    g = rf.gaussian_field(pts, lc, 2)
    # sd of a spatial mean over area A is sqrt(pi Lc^2 / A) = 0.03 here; allow 4 of them
    assert abs(g.mean()) < 0.12 and g.std() == pytest.approx(1.0, abs=0.06)


def test_below_the_point_spacing_the_field_is_independent():
    grid = np.stack(np.meshgrid(*[np.arange(30)] * 3, indexing="ij"), -1).reshape(-1, 3) * 0.005
    assert rf.point_spacing(grid) == pytest.approx(0.005, rel=1e-9)
    auto = rf.weibull_field(grid, 1300.0, cv=0.4, corr_length=0.0015, seed=4)
    indep = rf.weibull_field(grid, 1300.0, cv=0.4, corr_length=0.0015, seed=4, method="independent")
    assert np.array_equal(auto, indep)
    g = rf.gaussian_field(grid, 0.0015, 4)
    neighbour = np.corrcoef(g[:-1], g[1:])[0, 1]
    assert abs(neighbour) < 0.03


def test_same_seed_same_field_other_seed_other_field():
    pts = np.random.default_rng(0).random((5000, 3)) * 0.1
    for lc in (0.0, 0.02):
        a = rf.weibull_field(pts, 1300.0, cv=0.4, corr_length=lc, seed=9)
        b = rf.weibull_field(pts, 1300.0, cv=0.4, corr_length=lc, seed=9)
        c = rf.weibull_field(pts, 1300.0, cv=0.4, corr_length=lc, seed=10)
        assert np.array_equal(a, b)
        assert not np.allclose(a, c)


def test_bad_arguments_raise():
    pts = np.zeros((4, 3))
    with pytest.raises(ValueError):
        rf.weibull_field(pts, 1300.0, cv=0.4, shape=2.0)
    with pytest.raises(ValueError):
        rf.weibull_field(pts, 1300.0)
    with pytest.raises(ValueError):
        rf.gaussian_field(pts, 0.01, 0, method="kriging")
    with pytest.raises(ValueError):
        rf.weibull_scale_shape(-1.0, 0.4)
