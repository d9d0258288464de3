"""The clap schedule T(n), A(n) and the wrists' path (paper eq. 1-6; SPEC section 4)."""

import numpy as np

from clapview.errors import ClapviewError

MEAN_PERIOD_S = 0.28  # T_avg, from the clap-sound measurements the paper cites [14]
MEAN_AMPLITUDE = 0.5  # A_avg, half a shoulder width, chosen by the paper from video
WRIST_X = 0.275  # eq. 1
WRIST_Y = -0.686  # eq. 2
PALM_HALF_THICKNESS = 0.0125  # eq. 3: half the palm thickness 0.025


def clap_periods(noise, period_coefficient, mean_period=MEAN_PERIOD_S):
    """T(n) = T_avg (1 + T_f/100 D(n)), paper eq. 5. Raises if any period is not positive."""
    periods = mean_period * (1 + period_coefficient / 100 * np.asarray(noise, dtype=np.float64))
    if not np.all(periods > 0):
        raise ClapviewError(
            f"T_f = {period_coefficient} makes a clap period non-positive "
            f"(min {periods.min():.4g} s): use a smaller magnitude"
        )
    return periods


def clap_amplitudes(noise, amplitude_coefficient, mean_amplitude=MEAN_AMPLITUDE):
    """A(n) = A_avg (1 + A_f/100 D(n)), paper eq. 6. Raises if any amplitude is not positive."""
    amplitudes = mean_amplitude * (
        1 + amplitude_coefficient / 100 * np.asarray(noise, dtype=np.float64)
    )
    if not np.all(amplitudes > 0):
        raise ClapviewError(
            f"A_f = {amplitude_coefficient} makes a clap amplitude non-positive "
            f"(min {amplitudes.min():.4g}): use a smaller magnitude"
        )
    return amplitudes


def clap_starts(periods):
    """S(n) = T(0) + ... + T(n-1) for n = 0..len(periods); the last entry is the duration."""
    return np.concatenate(([0.0], np.cumsum(periods)))


def clap_at(times, periods):
    """For each time t: the clap n with S(n) <= t < S(n+1) and t_n = t - S(n).

    Beyond the last clap the schedule loops from clap 0 (SPEC section 4).
    """
    starts = clap_starts(periods)
    looped = np.mod(np.asarray(times, dtype=np.float64), starts[-1])
    claps = np.searchsorted(starts, looped, side="right") - 1
    claps = np.clip(claps, 0, len(periods) - 1)
    return claps, looped - starts[claps]


def hand_gap(t_in_clap, period, amplitude):
    """s(t_n) = A(n)/4 (sin(2 pi t_n / T(n) - pi/2) + 1), paper eq. 4."""
    return amplitude / 4 * (np.sin(2 * np.pi * t_in_clap / period - np.pi / 2) + 1)


def wrist_targets(t_in_clap, period, amplitude):
    """W_L and W_R, shape (frames, 2, 3), paper eq. 1-3: the palms rest together at z = 0."""
    z_left = np.maximum(hand_gap(t_in_clap, period, amplitude), PALM_HALF_THICKNESS)
    wrists = np.empty((len(z_left), 2, 3))
    wrists[:, :, 0] = WRIST_X
    wrists[:, :, 1] = WRIST_Y
    wrists[:, 0, 2] = z_left
    wrists[:, 1, 2] = -z_left
    return wrists


def frame_count(duration_s, fps):
    """Frames k with t = k / fps inside [0, duration): 11,235 for 149.8 s at 75 Hz."""
    if fps <= 0:
        raise ClapviewError(f"the frame rate must be positive, got {fps}")
    # 149.8 * 75 is 11235 up to rounding; a frame that lands on the end belongs to the loop.
    return int(np.ceil(duration_s * fps - 1e-9))
