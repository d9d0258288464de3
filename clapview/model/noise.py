"""1/f^beta noise series D_beta(n) and their spectral exponent estimates.

Paper (Yamada, Sato, Asoh), eq. 7 and 8; the filter is Kasdin's (Proc. IEEE 83(5), 1995,
"Discrete simulation of colored noise and stochastic processes and 1/f^alpha power law
noise generation"). SPEC section 3 fixes the length, the white noise and the scaling.
"""

import math

import numpy as np

from clapview.errors import ClapviewError

# scipy.signal and scipy.stats take ~0.75 s to import, and only the spectral fits need
# them: they are imported there, so that presenting stimuli starts fast.

FILTER_LENGTH = 535  # N of eq. 8: the sum runs over l = 0..N
CLAP_COUNT = 535  # 535 claps x 0.28 s = 149.8 s
FIT_MIN_FREQUENCY = 0.01  # the paper fits the periodogram above relative frequency 0.01


def check_beta(beta):
    """Raise ClapviewError unless beta is a finite number >= 0."""
    if not np.isfinite(beta) or beta < 0:
        raise ClapviewError(f"beta must be a finite number >= 0, got {beta}")


def kasdin_impulse_response(beta, length=FILTER_LENGTH):
    """h(0..length) of paper eq. 7: h(0) = 1, h(l) = h(l-1) * (beta/2 + l - 1) / l.

    Returns length + 1 coefficients. beta = 0 gives a unit impulse, beta = 2 all ones.
    """
    check_beta(beta)
    lags = np.arange(1, length + 1, dtype=np.float64)
    return np.concatenate(([1.0], np.cumprod((beta / 2 + lags - 1) / lags)))


def noise_series(beta, seed, n=CLAP_COUNT, length=FILTER_LENGTH):
    """D_beta(n) of paper eq. 8, scaled to sample mean 0 and population variance 1.

    White noise I = default_rng(seed).standard_normal(n + length); the first `length`
    samples are the filter's history, so every output sample is a full convolution sum.

    Every sum runs left to right (the convolution over l = 0..N, the mean and the variance
    over n), so a seed gives the same bits on every machine and in any language with a
    plain loop: np.convolve and np.sum reassociate (np.convolve through the BLAS's dot,
    whose order follows the CPU: an AVX2 and an AVX-512 machine differed in the last bit),
    and the shipped files are checked bit for bit against their seeds.
    """
    check_beta(beta)
    if n < 2:
        raise ClapviewError("a noise series needs at least two samples")
    white = np.random.default_rng(seed).standard_normal(n + length)
    h = kasdin_impulse_response(beta, length)
    filtered = np.zeros(n)
    for lag, coefficient in enumerate(h):
        filtered += coefficient * white[length - lag:length - lag + n]
    mean = _sum_in_order(filtered) / n
    deviations = filtered - mean
    sd = math.sqrt(_sum_in_order(deviations * deviations) / n)
    if sd == 0:
        raise ClapviewError("a noise series with no variance cannot be scaled")
    return deviations / sd


def _sum_in_order(values):
    """values[0] + values[1] + ... left to right (np.add.accumulate is sequential)."""
    return float(np.add.accumulate(values)[-1])


def periodogram_bins(series):
    """Relative frequencies f >= 0.01 and the periodogram P(f) there (DC excluded)."""
    from scipy import signal

    frequencies, power = signal.periodogram(series, fs=1.0, detrend=False)
    keep = frequencies >= FIT_MIN_FREQUENCY
    return frequencies[keep], power[keep]


def fit_beta_literal(series):
    """The paper's estimate: minus the least-squares slope of log P against log f."""
    from scipy import stats

    frequencies, power = periodogram_bins(series)
    return -stats.linregress(np.log(frequencies), np.log(power)).slope


def fit_beta_exact(series):
    """Minus the slope of log P against log |2 sin(pi f)|.

    Kasdin's discrete process has power spectrum proportional to |2 sin(pi f)|^-beta, so
    this estimate has expectation beta, where the literal one has about 0.871 beta.
    """
    from scipy import stats

    frequencies, power = periodogram_bins(series)
    return -stats.linregress(np.log(2 * np.sin(np.pi * frequencies)), np.log(power)).slope


def expected_literal_fit(beta, n=CLAP_COUNT):
    """What fit_beta_literal averages to: the literal fit of the exact spectrum's shape."""
    from scipy import stats

    frequencies = np.fft.rfftfreq(n)
    frequencies = frequencies[frequencies >= FIT_MIN_FREQUENCY]
    log_spectrum = -beta * np.log(2 * np.sin(np.pi * frequencies))
    return -stats.linregress(np.log(frequencies), log_spectrum).slope


SHIPPED_TOLERANCE = 0.05  # shipped series' exact-spectrum fit lies within +-0.05 of beta
SEED_SEARCH_LIMIT = 10_000


def first_passing_seed(beta, base_seed, tolerance=SHIPPED_TOLERANCE, n=CLAP_COUNT):
    """The first seed base_seed, base_seed + 1, ... whose series fits beta within tolerance."""
    check_beta(beta)
    for seed in range(base_seed, base_seed + SEED_SEARCH_LIMIT):
        if abs(fit_beta_exact(noise_series(beta, seed, n)) - beta) <= tolerance:
            return seed
    raise ClapviewError(
        f"no seed in {base_seed}..{base_seed + SEED_SEARCH_LIMIT - 1} gives a series "
        f"within {tolerance} of beta = {beta}"
    )
