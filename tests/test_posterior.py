"""The calibration's posterior machinery on synthetic simulators of known answer: Gaussian-
process emulators, the MCMC, and what the samples are said to mean."""

import numpy as np
import pytest

from galton.studies.factors import Factor
from galton.studies.posterior import Emulator, describe, log_posterior, maximin_points, sample


def _posterior(simulator, measured, uncertainty, k, trials=40, noise=0.002, seed=0):
    rng = np.random.default_rng(seed)
    z = rng.random((trials, k))
    values = simulator(z) + noise * rng.standard_normal((trials, len(measured)))
    emulator = Emulator(z, values, np.full_like(values, noise), seed)
    return sample(log_posterior(emulator, measured, uncertainty), k, seed, steps=1500)


def test_a_linear_simulator_gives_the_analytic_gaussian_posterior():
    # y = 2 z0 + 0.5 z1, y2 = z1, measured 1.2 ± 0.04 and 0.4 ± 0.02: z1 = 0.4 ± 0.02 and
    # z0 = (1.2 - 0.5 z1) / 2 = 0.5 ± sqrt(0.04² + (0.5 * 0.02)²) / 2 = 0.5 ± 0.0206.
    chain = _posterior(lambda z: np.column_stack([2 * z[:, 0] + 0.5 * z[:, 1], z[:, 1]]), [1.2, 0.4], [0.04, 0.02],
                       2)
    assert np.mean(chain.z, axis=0) == pytest.approx([0.5, 0.4], abs=0.01)
    assert np.std(chain.z, axis=0) == pytest.approx([0.0206, 0.02], rel=0.25)
    assert 0.15 < chain.acceptance < 0.8


def test_a_degenerate_pair_is_reported_as_a_valley_and_its_direction():
    # Only a + b is measured: the data fix a + b and leave a - b free. A false point would have
    # narrow marginals; the valley has wide ones along a line.
    factors = [Factor("a", 0.0, 1.0), Factor("b", 0.0, 2.0)]
    chain = _posterior(lambda z: (z[:, 0] + 2 * z[:, 1])[:, None], [1.5], [0.02], 2)
    x = np.column_stack([chain.z[:, 0], 2 * chain.z[:, 1]])
    assert np.all(np.abs(x[:, 0] + x[:, 1] - 1.5) < 0.12)  # every sample lies in the valley
    result = describe(chain, factors)
    (group,) = result["degenerate"]
    assert set(group["factors"]) == {"a", "b"} and group["correlation"] < -0.6
    fixed, free = sorted(result["directions"], key=lambda d: d["shrink"])
    assert fixed["kind"] == "fixed" and free["kind"] == "free"
    # in range-standardised units the valley a + b = const runs along (1, -2)/sqrt(5) of (z_a, z_b) spans
    direction = np.array([free["vector"]["a"], free["vector"]["b"]])
    assert abs(np.dot(direction, [1, -0.5]) / np.linalg.norm([1, -0.5])) > 0.95
    assert free["step"]["a"] * free["step"]["b"] < 0  # one goes up as the other goes down
    assert "free" in free["text"] and "a " in free["text"] and "b " in free["text"]
    assert result["intervals_95"]["a"]["high"] - result["intervals_95"]["a"]["low"] > 0.5


def test_an_estimate_on_a_range_end_is_said_to_be_pushed_there():
    factors = [Factor("a", 0.0, 1.0)]
    pushed = describe(_posterior(lambda z: z, [-0.2], [0.05], 1), factors)
    assert pushed["intervals_95"]["a"]["pushed"] == "low" and pushed["intervals_95"]["a"]["at_bound"]
    inside = describe(_posterior(lambda z: z, [0.5], [0.05], 1), factors)
    assert inside["intervals_95"]["a"]["pushed"] is None
    assert inside["estimate"]["a"] == pytest.approx(0.5, abs=0.05)


def test_emulator_noise_widens_the_posterior_instead_of_faking_precision():
    # The same simulator, trials ten times noisier: the posterior must not stay as narrow.
    simulator = lambda z: 2 * z  # noqa: E731
    quiet = _posterior(simulator, [1.0], [0.01], 1, noise=0.002)
    noisy = _posterior(simulator, [1.0], [0.01], 1, noise=0.05, trials=12)
    assert np.std(noisy.z) > 1.3 * np.std(quiet.z)
    assert abs(np.mean(noisy.z) - 0.5) < 3 * np.std(noisy.z)


def test_maximin_points_spread_inside_the_candidates():
    rng = np.random.default_rng(0)
    candidates = rng.random((300, 2)) * [0.2, 1.0]  # a thin strip
    chosen = maximin_points(candidates, np.empty((0, 2)), 5, first=candidates[0])
    assert len(chosen) == 5 and np.all(chosen[:, 0] <= 0.2)
    assert np.ptp(chosen[:, 1]) > 0.7  # spread along the strip, not clustered
