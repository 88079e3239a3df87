"""Analyses on synthetic processes with known answers, and FFT against the O(N²) definitions."""

import numpy as np
import pytest
from scipy import stats

from galton.analysis import (exit_distribution, free_fall_bounds, mean_with_interval, msd_diffusion,
                             per_series, per_series_direct, radial_dispersion, vacf_diffusion, variance_diffusion)
from galton.analysis.correlation import as_padded


def _ragged(rng, count=7, low=5, high=60):
    return [rng.normal(size=rng.integers(low, high)).cumsum() for _ in range(count)]


@pytest.mark.parametrize("kind", ["msd", "acf"])
def test_fft_equals_direct_sum_on_unequal_lengths(kind):
    values, lengths = as_padded(_ragged(np.random.default_rng(0)))
    fast = per_series(values, lengths, kind)
    slow = per_series_direct(values, lengths, kind)
    assert np.array_equal(np.isnan(fast), np.isnan(slow))
    assert np.nanmax(np.abs(fast - slow)) < 1e-10


def test_fft_in_chunks_equals_one_pass():
    values, lengths = as_padded(_ragged(np.random.default_rng(1), count=20))
    assert np.allclose(per_series(values, lengths, "msd", chunk=3), per_series(values, lengths, "msd"),
                       equal_nan=True, rtol=0, atol=1e-10)


def test_gaps_inside_a_series_are_refused():
    with pytest.raises(ValueError, match="gap"):
        as_padded(np.array([[1.0, np.nan, 2.0]]))


def test_still_particle_has_zero_msd():
    result = msd_diffusion(np.full((4, 50), 0.3))
    assert np.allclose(result.msd, 0.0) and result.diffusion == pytest.approx(0.0, abs=1e-15)


def test_ballistic_motion_has_msd_v2_tau2():
    dt, v = 0.01, 0.2
    t = np.arange(100) * dt
    result = msd_diffusion(np.vstack([v * t, 1.0 - v * t]), dt=dt)
    assert np.allclose(result.msd, (v * result.lag) ** 2, rtol=1e-9, atol=1e-15)


def _random_walks(d, dt, drops, steps, seed):
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(0.0, np.sqrt(2 * d * dt), (drops, steps)), axis=1)


def test_random_walk_gives_d_by_msd_and_by_exit_variance():
    d, dt = 2.5e-4, 1e-3
    walks = _random_walks(d, dt, 400, 1000, seed=2)
    msd = msd_diffusion(walks, dt=dt)
    assert abs(msd.diffusion - d) < 3 * msd.diffusion_stderr
    assert msd.diffusion_stderr < 0.1 * d
    exit_d, exit_err = variance_diffusion(walks[:, -1], walks.shape[1] * dt)
    assert abs(exit_d - d) < 3 * exit_err


def test_msd_of_unequal_walks_still_gives_d():
    d, dt = 1e-4, 1e-3
    rng = np.random.default_rng(3)
    walks = [np.cumsum(rng.normal(0, np.sqrt(2 * d * dt), n)) for n in rng.integers(600, 1200, 300)]
    msd = msd_diffusion(walks, dt=dt)
    assert abs(msd.diffusion - d) < 3 * msd.diffusion_stderr


def _ornstein_uhlenbeck(d, tau, dt, drops, steps, seed):
    """Velocities with VACF (D/τ) exp(-|t|/τ), started in equilibrium: D = ∫ VACF."""
    rng = np.random.default_rng(seed)
    sigma = np.sqrt(d / tau)
    decay = np.exp(-dt / tau)
    v = np.empty((drops, steps))
    v[:, 0] = rng.normal(0, sigma, drops)
    kicks = rng.normal(0, sigma * np.sqrt(1 - decay**2), (drops, steps))
    for i in range(1, steps):
        v[:, i] = decay * v[:, i - 1] + kicks[:, i]
    return v


def test_ornstein_uhlenbeck_gives_d_and_correlation_time():
    d, tau, dt = 1.2e-4, 0.02, 1e-3
    v = _ornstein_uhlenbeck(d, tau, dt, 300, 2000, seed=4)
    vacf = vacf_diffusion(v, dt)
    assert abs(vacf.diffusion - d) < 3 * vacf.diffusion_stderr
    assert vacf.correlation_time == pytest.approx(tau, rel=0.05)
    assert vacf.cutoff > 3 * tau  # integrated past the decay, to where only noise is left
    x = np.cumsum(v, axis=1) * dt
    msd = msd_diffusion(x, dt=dt)  # same process, position route: 2 D τ at long lags
    assert abs(msd.diffusion - d) < 3 * msd.diffusion_stderr


def test_vacf_explicit_cutoff_is_used():
    v = _ornstein_uhlenbeck(1e-4, 0.02, 1e-3, 50, 500, seed=5)
    assert vacf_diffusion(v, 1e-3, cutoff=0.05).cutoff == pytest.approx(0.05)


def test_reference_convention_divides_by_three_dimensions():
    walks = _random_walks(1e-4, 1e-3, 100, 300, seed=6)
    standard = msd_diffusion(walks, dt=1e-3)
    reference = msd_diffusion(walks, dt=1e-3, convention="reference")
    assert reference.diffusion == pytest.approx(standard.diffusion / 3)
    v = np.diff(walks, axis=1) / 1e-3
    assert vacf_diffusion(v, 1e-3, convention="reference").diffusion == pytest.approx(
        vacf_diffusion(v, 1e-3).diffusion / 3)


def test_radial_method_is_exact_for_a_2d_gaussian():
    d, t = 3e-4, 2.0
    rng = np.random.default_rng(7)
    spread = rng.normal(0, np.sqrt(2 * d * t), (200_000, 2))
    result = radial_dispersion(spread, residence_time=t)
    assert result.diffusion == pytest.approx(d, rel=0.01)
    assert abs(result.intercept) < 0.01 * result.slope


def test_radial_method_bias_on_1d_is_as_documented():
    rng = np.random.default_rng(8)
    x = rng.normal(0, 1.0, 200_000)
    result = radial_dispersion(x, residence_time=1.0)
    true_d = 0.5
    assert result.diffusion / true_d == pytest.approx(0.61, abs=0.01)


@pytest.mark.parametrize("largest", [None, 400])
def test_radial_slope_stderr_is_the_spread_of_slopes_over_ensembles(largest):
    # The bootstrap's error against the slopes' real spread over independent ensembles of
    # 1000 drops; resampled 400 at a time (scaled by sqrt(400 / 1000)) as well.
    from galton.analysis.dispersion import RADIAL_BOOTSTRAP_SIZE, _slope_stderr

    rng = np.random.default_rng(21)
    ensembles = [rng.normal(0, 1.0, 1000) for _ in range(80)]
    slopes = [radial_dispersion(x).slope for x in ensembles]
    errors = [_slope_stderr(np.abs(x), largest=largest or RADIAL_BOOTSTRAP_SIZE, seed=k)
              for k, x in enumerate(ensembles)]
    assert np.mean(errors) / np.std(slopes, ddof=1) == pytest.approx(1.0, abs=0.2)


def test_radial_resamples_are_fitted_as_one_fit_each():
    from galton.analysis.dispersion import RADIAL_BOOTSTRAP, _radial_fit, _radial_slopes, _slope_stderr

    rng = np.random.default_rng(22)
    radii = np.sort(np.abs(rng.normal(size=(4, 300))).round(2), axis=1)  # rounded: many ties
    assert _radial_slopes(radii) == pytest.approx([_radial_fit(row)[3][0] for row in radii], rel=1e-12)
    # the whole bootstrap against its resamples drawn and fitted one at a time
    radius = np.sort(radii[0])
    picks = np.random.default_rng(3).integers(0, len(radius), (RADIAL_BOOTSTRAP, len(radius)))
    one_by_one = [_radial_fit(radius[row])[3][0] for row in picks]
    assert _slope_stderr(radii[0], seed=3) == pytest.approx(np.std(one_by_one, ddof=1), rel=1e-9)


def test_gaussian_exit_distribution_passes_normality():
    rng = np.random.default_rng(9)
    dist = exit_distribution(rng.normal(0.01, 0.03, 3000))
    assert dist.mean == pytest.approx(0.01, abs=3 * 0.03 / np.sqrt(3000))
    assert dist.std == pytest.approx(0.03, rel=0.05)
    assert not dist.multimodal and dist.peaks == 1
    assert all(test["p_value"] > 1e-3 for test in dist.normality.values())
    assert dist.counts.sum() == 3000


def test_bimodal_and_u_shaped_exits_are_flagged():
    rng = np.random.default_rng(10)
    bimodal = np.concatenate([rng.normal(-1, 0.2, 2000), rng.normal(1, 0.2, 2000)])
    dist = exit_distribution(bimodal)
    assert dist.multimodal and dist.peaks == 2
    assert dist.normality["shapiro_wilk"]["p_value"] < 1e-6
    u = np.sin(rng.uniform(-np.pi / 2, np.pi / 2, 4000))  # arcsine law: U-shaped
    assert exit_distribution(u).u_shaped


def test_bin_width_is_respected():
    dist = exit_distribution(np.random.default_rng(11).normal(0, 1, 500), bin_width=0.25)
    assert np.allclose(np.diff(dist.bin_edges), 0.25)


def test_confidence_interval_covers_the_mean():
    rng = np.random.default_rng(12)
    hits = 0
    for _ in range(400):
        ci = mean_with_interval(rng.normal(5.0, 2.0, 30))
        hits += ci.low <= 5.0 <= ci.high
    assert stats.binomtest(hits, 400, 0.95).pvalue > 1e-3


def test_free_fall_bounds():
    speed, time = free_fall_bounds(0.4, 9.8)
    assert speed == pytest.approx(np.sqrt(2 * 9.8 * 0.4)) and time == pytest.approx(np.sqrt(2 * 0.4 / 9.8))
    assert free_fall_bounds(0.4, 9.8, "reference")[1] == pytest.approx(np.sqrt(0.4 / (2 * 9.8)))


@pytest.mark.parametrize("n", [12, 200, 5000])
def test_binned_density_estimate_matches_scipys_kde(n):
    from scipy import stats

    from galton.analysis.distribution import density_estimate

    rng = np.random.default_rng(n)
    x = np.concatenate([rng.normal(-1, 0.3, n // 2), rng.normal(1.5, 0.6, n - n // 2)])
    grid, density, bandwidth = density_estimate(x)
    reference = stats.gaussian_kde(x)
    assert bandwidth == pytest.approx(reference.factor * np.std(x, ddof=1))
    assert np.max(np.abs(density - reference(grid))) < 0.01 * density.max()


def test_bootstrap_means_are_the_nan_means_of_the_resampled_trajectories():
    from galton.analysis.diffusion import _bootstrap_means, _bootstrap_rows

    rng = np.random.default_rng(1)
    per = rng.normal(size=(300, 50))
    per[rng.random(per.shape) < 0.3] = np.nan  # ended trajectories
    per[:, -1] = np.nan  # a lag no trajectory reaches
    with np.errstate(invalid="ignore"), pytest.warns(RuntimeWarning):
        direct = np.array([np.nanmean(per[rows], axis=0) for rows in _bootstrap_rows(len(per), 5)])
    weighted = _bootstrap_means(per, 5)
    np.testing.assert_array_equal(np.isnan(weighted), np.isnan(direct))
    np.testing.assert_allclose(weighted, direct, rtol=1e-12, atol=1e-15)
