import math
import numpy as np
import pytest

from clapview.errors import ClapviewError
from clapview.model import noise


def test_filter_coefficients_are_exact():
    assert np.array_equal(noise.kasdin_impulse_response(0.0)[:4], [1.0, 0.0, 0.0, 0.0])
    assert np.all(noise.kasdin_impulse_response(0.0)[1:] == 0)
    assert np.all(noise.kasdin_impulse_response(2.0) == 1.0)
    assert np.array_equal(noise.kasdin_impulse_response(1.0)[:5],
                          [1.0, 0.5, 0.375, 0.3125, 0.2734375])
    assert len(noise.kasdin_impulse_response(1.0)) == noise.FILTER_LENGTH + 1


def test_series_is_the_full_convolution_sum_of_eq_8():
    beta, seed, n, length = 1.3, 7, 40, 12
    white = np.random.default_rng(seed).standard_normal(n + length)
    h = noise.kasdin_impulse_response(beta, length)
    direct = np.array([sum(h[l] * white[k + length - l] for l in range(length + 1))
                       for k in range(n)])
    expected = (direct - direct.mean()) / direct.std()
    assert np.allclose(noise.noise_series(beta, seed, n, length), expected, atol=1e-12)


@pytest.mark.parametrize("beta", [0.0, 1.0, 2.0])
def test_every_sum_runs_left_to_right_so_every_machine_gets_the_same_bits(beta):
    """Plain Python loops, one float operation at a time: what any IEEE machine computes,
    whatever its BLAS or SIMD width, and what the shipped files are checked against."""
    n, length, seed = 40, noise.FILTER_LENGTH, 7
    white = np.random.default_rng(seed).standard_normal(n + length).tolist()
    h = noise.kasdin_impulse_response(beta, length).tolist()
    filtered = []
    for k in range(n):
        total = 0.0
        for lag in range(length + 1):
            total += h[lag] * white[k + length - lag]
        filtered.append(total)
    mean = 0.0
    for value in filtered:
        mean += value
    mean /= n
    deviations = [value - mean for value in filtered]
    variance = 0.0
    for d in deviations:
        variance += d * d
    sd = math.sqrt(variance / n)
    expected = np.array([d / sd for d in deviations])
    assert np.array_equal(noise.noise_series(beta, seed, n=n), expected)


@pytest.mark.parametrize("beta", [0.0, 0.5, 1.0, 2.0, 3.7])
def test_same_seed_same_series_scaled_to_mean_0_variance_1(beta):
    a = noise.noise_series(beta, 123)
    b = noise.noise_series(beta, 123)
    assert a.tobytes() == b.tobytes()
    assert len(a) == noise.CLAP_COUNT
    assert abs(a.mean()) < 1e-12
    assert abs(a.var(ddof=0) - 1) < 1e-12
    assert not np.array_equal(a, noise.noise_series(beta, 124))


@pytest.mark.parametrize("beta", [-0.1, float("nan"), float("inf")])
def test_bad_beta_is_refused(beta):
    with pytest.raises(ClapviewError, match="beta"):
        noise.noise_series(beta, 1)


@pytest.mark.parametrize("beta", [0.0, 1.0, 2.0])
def test_estimators_average_to_their_expectations_over_500_seeds(beta):
    fits = np.array([[noise.fit_beta_literal(d), noise.fit_beta_exact(d)]
                     for d in (noise.noise_series(beta, seed) for seed in range(500))])
    mean = fits.mean(axis=0)
    standard_error = fits.std(axis=0, ddof=1) / np.sqrt(len(fits))
    literal_expectation = noise.expected_literal_fit(beta)
    assert abs(literal_expectation - 0.871 * beta) < 0.005
    assert abs(mean[0] - literal_expectation) < 3 * standard_error[0]
    assert abs(mean[1] - beta) < 3 * standard_error[1]


def test_first_passing_seed_is_the_first_within_tolerance():
    seed = noise.first_passing_seed(1.0, 0, tolerance=0.01)
    assert abs(noise.fit_beta_exact(noise.noise_series(1.0, seed)) - 1.0) <= 0.01
    for earlier in range(seed):
        assert abs(noise.fit_beta_exact(noise.noise_series(1.0, earlier)) - 1.0) > 0.01
