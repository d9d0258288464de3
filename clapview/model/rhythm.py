"""Rhythmic motions: what moves, along which path, with which waveform per cycle.

A motion is a description (RhythmicMotion) that the clap schedule's T(n) and A(n) drive:
T(n) is the length of cycle n and A(n) the size of its excursion (paper eq. 5, 6, for
every motion alike). Each hand's wrist target W moves along a straight path
W = origin + axis * d, and the head may turn about the neck's base by an angle d, with

    d = scale * A(n) * w(v),   v in [0, 1) the phase of the effector's own cycle,

clipped below at `hold` where the motion has one (the clap's palms rest together, eq. 3).
An effector `phase` cycles behind the motion's clock (0.5: anti-phase) runs on the same
cycles, shifted: at cycle n and phase u it is at cycle floor(n + u - phase) and phase
frac(n + u - phase), so every effector's path is continuous and a function of the
cycles' amplitudes alone (never of the periods). The paper's clap is `CLAP`, built from
schedule.py's constants so that its frames stay bit-identical; the other motions are
TOML files (clapview/motions/). Pure numpy, vectorised over frames; no files.
"""

from dataclasses import dataclass, field

import numpy as np

from clapview.model import schedule as sched
from clapview.model.body import DEFAULT_BODY

WAVEFORMS = ("raised_sine", "sine", "beat", "rest")
AMPLITUDE_UNITS = ("shoulder widths", "degrees")


def waveform_value(waveform, phase, strike=0.25, angle=None):
    """w(v) of a waveform at cycle phases v in [0, 1):

    raised_sine  (1 - cos 2 pi v) / 2 = (sin(2 pi v - pi/2) + 1) / 2, 0 at v = 0, 1 at 1/2
                 (the paper's eq. 4 over A/2);
    sine         sin 2 pi v, a swing to either side of the origin;
    beat         a slow lift (1 - cos(pi v / (1 - s))) / 2 over the first 1 - s of the
                 cycle, then a strike 1 - ((v - 1 + s) / s)^2 that lands, still moving,
                 at v = 1 (s = `strike`, the strike's share of the cycle);
    rest         0: the effector stays at its origin.
    `angle` (2 pi v, where the caller has it in the paper's own form) is used instead of
    2 pi v so that the clap's frames keep the bits of eq. 4.
    """
    phase = np.asarray(phase, dtype=np.float64)
    turn = 2 * np.pi * phase if angle is None else angle
    if waveform == "raised_sine":
        return (np.sin(turn - np.pi / 2) + 1) / 2
    if waveform == "sine":
        return np.sin(turn)
    if waveform == "beat":
        lift = (1 - np.cos(np.pi * phase / (1 - strike))) / 2
        fall = 1 - ((phase - (1 - strike)) / strike) ** 2
        return np.where(phase < 1 - strike, lift, fall)
    if waveform == "rest":
        return np.zeros_like(phase)
    raise ValueError(f"unknown waveform {waveform!r}")


@dataclass(frozen=True)
class Path:
    """One effector's cycle: d = scale * A(n) * w(v), at least `hold`."""

    waveform: str = "rest"
    axis: tuple = (0.0, 0.0, 0.0)  # a wrist's direction of travel; the head's turning axis
    scale: float = 0.0  # shoulder widths (wrist) or degrees (head) per unit of A(n)
    hold: float | None = None  # d never below this (the clap's palms resting together)
    phase: float = 0.0  # cycles behind the motion's clock
    strike: float = 0.25  # a beat's strike, as a share of the cycle

    @property
    def moves(self):
        return self.waveform != "rest" and self.scale != 0

    def cycles(self, clock):
        """(cycle index, phase v, angle or None) of this effector at each frame."""
        claps, t_in_clap, period = clock.claps, clock.t_in_clap, clock.periods
        if self.phase == 0:
            return claps, t_in_clap / period, 2 * np.pi * t_in_clap / period
        position = claps + t_in_clap / period - self.phase
        return np.floor(position).astype(int), position - np.floor(position), None

    def raw(self, clock):
        """scale * A * w(v) before the hold (the clap's hand gap s(t) of eq. 4), at each
        frame of `clock`."""
        cycle, phase, angle = self.cycles(clock)
        amplitude = clock.amplitude_of(cycle)
        return (self.scale * amplitude) * waveform_value(self.waveform, phase, self.strike,
                                                         angle)

    def displacement(self, clock):
        """d at each frame of `clock`."""
        raw = self.raw(clock)
        return raw if self.hold is None else np.maximum(raw, self.hold)


@dataclass(frozen=True)
class Hand:
    """A wrist target's path from its origin, the way its palm faces (the palm plane's
    outward normal) and the point its elbow bends toward (two-bone IK's pole)."""

    origin: tuple
    path: Path
    facing: tuple
    elbow_pole: tuple


@dataclass(frozen=True)
class Prop:
    """A still rounded box beside the figure (the drum's surface), with its colour."""

    name: str
    center: tuple
    half_extents: tuple
    corner_radius: float
    colour: tuple


@dataclass(frozen=True)
class RhythmicMotion:
    """A motion as data: the two hands' paths (left, right), the head's turn if it moves,
    still props, the pairs of parts that may touch, and the T_avg and A_avg that table 1's
    conditions fluctuate (eq. 5, 6)."""

    name: str
    description: str
    mean_period_s: float  # T_avg of eq. 5
    mean_amplitude: float  # A_avg of eq. 6, in amplitude_unit
    amplitude_unit: str
    hands: tuple  # (left, right) Hands
    head: Path | None = None  # the head's turn about the neck's base, degrees
    props: tuple = ()
    touching: frozenset = field(default_factory=frozenset)  # part pairs that may touch
    source: str = "built-in"  # where the description came from

    @property
    def moving_parts(self):
        parts = [f"hand_{side}" for side, hand in zip("lr", self.hands) if hand.path.moves]
        return parts + (["head"] if self.head is not None and self.head.moves else [])

    def contact_path(self):
        """The path whose hold marks a contact (the first hand's, where it has one)."""
        first = self.hands[0].path
        return first if first.hold is not None else None


def _clap():
    """The paper's clap (eq. 1-4): the wrists at (0.275, -0.686, +-z_L), z_L = A/4 (sin(2 pi
    t/T - pi/2) + 1) at least 0.0125, the palms facing each other; the elbows bend toward
    SPEC section 2's pole, mirrored in z = 0."""
    pole = DEFAULT_BODY.elbow_pole
    origin = (sched.WRIST_X, sched.WRIST_Y, 0.0)
    path = Path("raised_sine", (0.0, 0.0, 1.0), 0.5, sched.PALM_HALF_THICKNESS)
    mirrored = Path("raised_sine", (0.0, 0.0, -1.0), 0.5, sched.PALM_HALF_THICKNESS)
    return RhythmicMotion(
        name="clap",
        description="both hands clap in front of the chest, palms together (the paper's)",
        mean_period_s=sched.MEAN_PERIOD_S, mean_amplitude=sched.MEAN_AMPLITUDE,
        amplitude_unit="shoulder widths",
        hands=(Hand(origin, path, (0.0, 0.0, -1.0), pole),
               Hand(origin, mirrored, (0.0, 0.0, 1.0), (pole[0], pole[1], -pole[2]))),
        touching=frozenset({frozenset(("hand_l", "hand_r"))}))


CLAP = _clap()


@dataclass(frozen=True)
class Clock:
    """Where each frame falls in the schedule: its cycle n, the time t_n into it and T(n)
    (schedule.clap_at), with the whole schedule's A(n) for effectors on other cycles."""

    claps: np.ndarray
    t_in_clap: np.ndarray
    periods: np.ndarray  # T(n) of each frame's cycle
    amplitudes: np.ndarray  # A(n) of every cycle of the schedule

    def amplitude_of(self, cycles):
        """A of cycles n (looped past either end, as the schedule loops)."""
        return self.amplitudes[np.mod(cycles, len(self.amplitudes))]


def wrist_targets(motion, clock):
    """W_L and W_R, (frames, 2, 3): each hand's origin + axis * d."""
    wrists = np.empty((len(clock.claps), 2, 3))
    for k, hand in enumerate(motion.hands):
        d = hand.path.displacement(clock)
        wrists[:, k] = np.asarray(hand.origin) + np.asarray(hand.path.axis) * d[:, None]
    return wrists


def head_angles(motion, clock):
    """The head's turn in degrees at each frame, or None where the motion keeps it still."""
    if motion.head is None:
        return None
    return motion.head.displacement(clock)
