"""The paper's figures 3-5 from the model, drawn with matplotlib (headless, Agg)."""

from clapview.figures.png import figure_png  # first: it sets matplotlib's headless backend

import matplotlib.pyplot as plt  # noqa: E402,I001
import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402

from clapview.model import noise, schedule  # noqa: E402
from clapview.stimulus.series_files import SHIPPED_BETAS, load_series  # noqa: E402

KINDS = ("waveform", "series", "spectrum")


def _png(fig):
    return figure_png(fig, dpi=120)


def waveform(claps=4):
    """Figure 3: z_L over a few regular claps (T = 0.28 s, A = 0.5), with the palm rest."""
    times = np.linspace(0, claps * schedule.MEAN_PERIOD_S, 2000, endpoint=False)
    phase = np.mod(times, schedule.MEAN_PERIOD_S)
    gap = schedule.hand_gap(phase, schedule.MEAN_PERIOD_S, schedule.MEAN_AMPLITUDE)
    z_left = schedule.wrist_targets(phase, schedule.MEAN_PERIOD_S, schedule.MEAN_AMPLITUDE)[:, 0, 2]
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.plot(times, gap, ":", color="0.6", label="s(t) (eq. 4)")
    ax.plot(times, z_left, color="C0", label="$z_L(t)$ (eq. 3)")
    ax.axhline(schedule.PALM_HALF_THICKNESS, color="C3", lw=0.8, label="palm rest z = 0.0125")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("$z_L$ (shoulder widths)")
    ax.set_title("Left wrist z over four claps (paper fig. 3)")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return _png(fig)


def series():
    """Figure 4: the three shipped series D_beta(n)."""
    fig, axes = plt.subplots(len(SHIPPED_BETAS), 1, figsize=(7, 6), sharex=True)
    for ax, beta in zip(axes, SHIPPED_BETAS):
        ax.plot(load_series(beta), lw=0.8)
        ax.set_ylabel(f"$D_{{{beta:g}}}(n)$")
    axes[-1].set_xlabel("clap n")
    axes[0].set_title("Shipped noise series (paper fig. 4)")
    fig.tight_layout()
    return _png(fig)


def spectrum():
    """Figure 5: periodograms with the literal and the exact-spectrum fitted lines."""
    fig, axes = plt.subplots(1, len(SHIPPED_BETAS), figsize=(11, 3.6), sharey=True)
    for ax, beta in zip(axes, SHIPPED_BETAS):
        frequencies, power = noise.periodogram_bins(load_series(beta))
        literal = stats.linregress(np.log(frequencies), np.log(power))
        sine = np.log(2 * np.sin(np.pi * frequencies))
        exact = stats.linregress(sine, np.log(power))
        ax.loglog(frequencies, power, ".", ms=3, color="0.5")
        ax.loglog(frequencies, np.exp(literal.intercept + literal.slope * np.log(frequencies)),
                  color="C0", label=f"literal fit: β̂ = {-literal.slope:.3f}")
        ax.loglog(frequencies, np.exp(exact.intercept + exact.slope * sine),
                  color="C3", label=f"|2 sin πf| fit: β̂ = {-exact.slope:.3f}")
        ax.set_title(f"β = {beta:g}")
        ax.set_xlabel("relative frequency f")
        ax.legend(fontsize=8, loc="lower left")
    axes[0].set_ylabel("periodogram P(f)")
    fig.tight_layout()
    return _png(fig)


def plot(kind):
    """PNG bytes of one figure: waveform, series or spectrum."""
    return {"waveform": waveform, "series": series, "spectrum": spectrum}[kind]()
