"""From a condition and its noise series to the figure's motion at any frame times."""

from dataclasses import dataclass

import numpy as np

from clapview.model import rhythm
from clapview.model import schedule as sched
from clapview.model.body import DEFAULT_BODY, Pose, pose_from_wrists


@dataclass(frozen=True)
class ClapSchedule:
    """T(n) and A(n) of one condition at one magnitude (paper eq. 5, 6), and the motion
    they drive (rhythm.RhythmicMotion: the paper's clap unless another is chosen); a
    "clap" is one cycle of whichever motion it is."""

    periods: np.ndarray
    amplitudes: np.ndarray
    motion: rhythm.RhythmicMotion = rhythm.CLAP

    @property
    def duration_s(self):
        """S(n) at the end of the last clap: 149.8 s for 535 claps of mean 0.28 s."""
        return float(np.sum(self.periods))


def clap_schedule(condition, c_f, noise, motion=rhythm.CLAP):
    """The schedule of `condition` at magnitude c_f, driven by the series D_beta(n), for
    `motion` (its T_avg and A_avg).

    One series drives both T and A when a condition fluctuates both (eq. 5 and 6 share
    D_beta(n)); condition (x) uses none, so `noise` only sets its length there.
    """
    return ClapSchedule(
        periods=sched.clap_periods(noise, condition.period_coefficient(c_f),
                                   motion.mean_period_s),
        amplitudes=sched.clap_amplitudes(noise, condition.amplitude_coefficient(c_f),
                                         motion.mean_amplitude),
        motion=motion,
    )


@dataclass(frozen=True)
class Motion:
    """Per-frame kinematics: the clap (cycle), its phase, its T and A, the figure's joints
    and, where the motion turns it, the head's angle in degrees."""

    times: np.ndarray
    claps: np.ndarray
    t_in_clap: np.ndarray
    periods: np.ndarray
    amplitudes: np.ndarray
    pose: Pose
    head_degrees: np.ndarray = None


def clock_at(clap_schedule, times):
    """rhythm.Clock of each time t (seconds from the start; looped past the last clap)."""
    claps, t_in_clap = sched.clap_at(times, clap_schedule.periods)
    return rhythm.Clock(claps, t_in_clap, clap_schedule.periods[claps],
                        clap_schedule.amplitudes)


def pose_of(moving, clock, body=DEFAULT_BODY):
    """(Pose, the head's turn in degrees or None) of `moving` (a rhythm.RhythmicMotion) at
    each frame of `clock` (rhythm.Clock)."""
    head = rhythm.head_angles(moving, clock)
    pose = pose_from_wrists(rhythm.wrist_targets(moving, clock), moving.hands, body, head,
                            None if head is None else moving.head.axis)
    return pose, head


def motion_at(clap_schedule, times, body=DEFAULT_BODY):
    """The figure at each time t (seconds from the start; looped past the last clap)."""
    times = np.atleast_1d(np.asarray(times, dtype=np.float64))
    clock = clock_at(clap_schedule, times)
    pose, head = pose_of(clap_schedule.motion, clock, body)
    return Motion(times, clock.claps, clock.t_in_clap, clock.periods,
                  clap_schedule.amplitudes[clock.claps], pose, head)


def frame_times(frames, fps):
    """t = k / fps for frame numbers k (SPEC section 4)."""
    return np.asarray(frames, dtype=np.float64) / fps


TRAJECTORY_COLUMNS = (
    "frame,time,clap,t_in_clap,T,A,wl_x,wl_y,wl_z,wr_x,wr_y,wr_z,el_x,el_y,el_z,er_x,er_y,er_z"
).split(",")


HEAD_COLUMNS = ("head_x", "head_y", "head_z", "head_deg")  # where the motion turns it


def trajectory_columns(clap_schedule):
    """The trajectory's columns: SPEC section 11's, then the head's where the motion
    turns it (its centre, and its turn in degrees)."""
    return TRAJECTORY_COLUMNS + (list(HEAD_COLUMNS) if clap_schedule.motion.head else [])


def trajectory_table(frames, motion):
    """The columns of SPEC section 11's trajectory CSV, as a (frames, 18) float array,
    and HEAD_COLUMNS after them where the head turns."""
    pose = motion.pose
    head = []
    if motion.head_degrees is not None:
        head = [pose.head_centres, motion.head_degrees]
    return np.column_stack(
        [
            frames,
            motion.times,
            motion.claps,
            motion.t_in_clap,
            motion.periods,
            motion.amplitudes,
            pose.wrists[:, 0],
            pose.wrists[:, 1],
            pose.elbows[:, 0],
            pose.elbows[:, 1],
        ] + head
    )


def contact_onsets(clap_schedule, times, frame_s):
    """Whether each time is the first frame of a palm contact: the palms together (the
    hands' gap at or below half the palm thickness, where z_L(t) rests at 0.0125, paper
    eq. 3-4) and apart one frame (frame_s) before; before t = 0 they count as apart, so
    the first frame of the stimulus, palms together, is a contact. A motion without a
    hold (rhythm.RhythmicMotion.contact_path) has its first frame of each cycle instead."""
    times = np.atleast_1d(np.asarray(times, dtype=np.float64))

    path = clap_schedule.motion.contact_path()
    before = times - frame_s
    if path is None:  # no contact: the first frame of each cycle
        cycle = clock_at(clap_schedule, times).claps
        return (before < 0) | (cycle != clock_at(clap_schedule, np.maximum(before, 0.0)).claps)

    def together(t):
        return path.raw(clock_at(clap_schedule, t)) <= path.hold

    return together(times) & ((before < 0) | ~together(np.maximum(before, 0.0)))


def trajectory_data(clap_schedule, frames, fps, fmt="csv"):
    """The trajectory of `frames` (frame numbers) as the bytes `clapview trajectory`
    writes: CSV (a header of TRAJECTORY_COLUMNS, floats as repr gives them) or JSON."""
    import json

    table = trajectory_table(frames, motion_at(clap_schedule, frame_times(frames, fps)))
    columns = trajectory_columns(clap_schedule)
    integer = {"frame", "clap"}
    rows = [[int(value) if name in integer else value
             for name, value in zip(columns, row)] for row in table.tolist()]
    if fmt == "csv":
        lines = [",".join(columns)] + [",".join(map(repr, row)) for row in rows]
        return ("\n".join(lines) + "\n").encode()
    return (json.dumps([dict(zip(columns, row)) for row in rows]) + "\n").encode()
