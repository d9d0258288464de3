"""Whether a motion keeps the body whole and human: no part passing through another, and
every joint within its range (clapview.model.joints), over every cycle of a schedule.

A pose depends only on the cycles' amplitudes A(n) and the phase within each cycle
(rhythm.Path: never on T(n)), so conditions that share an amplitude sequence share their
poses; each distinct sequence is checked at `phases` evenly spaced phases of every cycle
(24 by default: denser than 75 Hz frames for any cycle under 0.32 s, and holding the
phases 0, 1/4, 1/2 and 3/4 where the waveforms turn). Pure numpy.
"""

from dataclasses import dataclass

import numpy as np

from clapview.model import body as body_model
from clapview.model import clearance, joints, rhythm
from clapview.model.motion import pose_of


@dataclass(frozen=True)
class MotionCheck:
    """What a check found: the smallest gap between parts that must not meet, the pair
    and the amplitude sequence's index where it was; the smallest gap of each pair allowed
    to touch; every joint's lowest and highest angle; and the joints out of range."""

    smallest_gap: float
    closest_pair: tuple
    touching_gaps: dict
    angle_ranges: dict
    outside_limits: dict
    poses: int

    @property
    def ok(self):
        return (self.smallest_gap > 0 and not self.outside_limits
                and all(gap > -1e-12 for gap in self.touching_gaps.values()))


def sampled_clock(motion, amplitudes, phases=24):
    """A rhythm.Clock at `phases` phases of every cycle of `amplitudes` (T is the motion's
    mean: a pose does not depend on it)."""
    cycles = len(amplitudes)
    claps = np.repeat(np.arange(cycles), phases)
    period = np.full(len(claps), motion.mean_period_s)
    u = np.tile(np.arange(phases) / phases, cycles)
    return rhythm.Clock(claps, u * period, period, np.asarray(amplitudes, dtype=np.float64))


def check(motion, amplitude_sequences, phases=24, body=body_model.DEFAULT_BODY):
    """MotionCheck of `motion` over each distinct sequence of `amplitude_sequences`."""
    distinct = {np.asarray(a, dtype=np.float64).tobytes(): np.asarray(a, dtype=np.float64)
                for a in amplitude_sequences}
    smallest, closest, touching, ranges, poses = np.inf, None, {}, {}, 0
    facings = np.array([hand.facing for hand in motion.hands])
    for index, amplitudes in enumerate(distinct.values()):
        pose, head = pose_of(motion, sampled_clock(motion, amplitudes, phases), body)
        figure = body_model.figure(pose, body, motion.props)
        poses += len(pose.wrists)
        for pair, gaps in clearance.part_clearances(figure).items():
            low = float(gaps.min())
            if frozenset(pair) in motion.touching:
                touching[pair] = min(touching.get(pair, np.inf), low)
            elif low < smallest:
                smallest, closest = low, pair + (index,)
        hands = [figure.slabs.names.index(name) for name in ("hand_l", "hand_r")]
        hand_axes = figure.slabs.axes[:, hands, 0]  # each hand's length axis
        for name, values in joints.joint_angles(pose, hand_axes, facings, head).items():
            seen = (float(np.min(values)), float(np.max(values)))
            old = ranges.get(name, (np.inf, -np.inf))
            ranges[name] = (min(old[0], seen[0]), max(old[1], seen[1]))
    return MotionCheck(smallest, closest, touching, ranges, joints.outside_limits(
        {name: np.array(r) for name, r in ranges.items()}), poses)
