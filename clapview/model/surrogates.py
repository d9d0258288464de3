"""Control surrogates of a noise series, for the question a reviewer asks of the paper's
finding: is it the 1/f structure of the fluctuation, or only that there is fluctuation?

- `phase`: the phase-randomised surrogate (Theiler et al., "Testing for nonlinearity in time
  series: the method of surrogate data", Physica D 58, 1992): the same periodogram exactly
  (every |FFT| bin kept, the mean and variance with it), random phases; the temporal
  correlation's power law kept, any other structure gone.
- `shuffle`: the same values in random order: the same distribution exactly, no temporal
  structure (a white spectrum on average).
- `white`: Gaussian white noise scaled to the series' mean and population variance.

Each is drawn from numpy's default_rng(seed): the same seed gives the same bits."""

import numpy as np

from clapview.errors import ClapviewError

CONTROLS = ("phase", "shuffle", "white")


def surrogate(series, control, seed):
    """The `control` surrogate of `series` drawn with `seed` (a whole number >= 0)."""
    series = np.asarray(series, dtype=np.float64)
    if control not in CONTROLS:
        raise ClapviewError(f"{control!r} is not a control ({', '.join(CONTROLS)})")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ClapviewError(f"a control's seed is a whole number >= 0, not {seed!r}")
    rng = np.random.default_rng(seed)
    if control == "shuffle":
        return rng.permutation(series)
    if control == "white":
        white = rng.standard_normal(len(series))
        white = (white - white.mean()) / white.std()
        return series.mean() + series.std() * white
    spectrum = np.fft.rfft(series)
    phases = rng.uniform(0, 2 * np.pi, len(spectrum))
    phases[0] = 0.0  # the mean stays
    if len(series) % 2 == 0:
        phases[-1] = 0.0  # the Nyquist bin stays real (its sign kept)
    return np.fft.irfft(spectrum * np.exp(1j * phases), n=len(series))


def check(series, control, seed, made):
    """Problems of `made` as the `control` surrogate of `series` with `seed` (none: it is
    the surrogate, bit for bit, and has the property it promises)."""
    problems = []
    if not np.array_equal(surrogate(series, control, seed), made):
        problems.append(f"{control} (seed {seed}) does not regenerate bit for bit")
    if control == "phase" and not np.allclose(np.abs(np.fft.rfft(made)),
                                              np.abs(np.fft.rfft(series)), rtol=0, atol=1e-9):
        problems.append("the phase surrogate's |FFT| is not the series'")
    if control == "shuffle" and not np.array_equal(np.sort(made), np.sort(series)):
        problems.append("the shuffle's values are not the series'")
    if control == "white" and not np.isclose(made.std(), series.std(), rtol=0, atol=1e-12):
        problems.append("the white noise's variance is not the series'")
    return problems
