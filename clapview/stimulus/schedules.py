"""The one composer of a stimulus: what it is (a table-1 condition at a magnitude, its
overrides, its control surrogate, its motion, the folder of its series) and what that makes
(the series that drives it, its clap schedule, its animation). Every command, the player,
the experiment, the stimulus sets and the web build describe a stimulus here; a new kind of
drive (a sound, a measured series) is a new field of Stimulus and a new branch of series.
"""

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from clapview.errors import ClapviewError
from clapview.model import conditions, noise, surrogates
from clapview.model.motion import clap_schedule
from clapview.model.rhythm import CLAP, RhythmicMotion
from clapview.scene.scene import Camera, StimulusScenes
from clapview.stimulus import series_files


@dataclass(frozen=True)
class Stimulus:
    """One stimulus, checked as it is made (ClapviewError on a mistake).

    `c_f` overrides the magnitude's coefficient (paper eq. 5-6), `beta` the condition's
    exponent (eq. 7), `seed` the series' seed (None: the shipped series of the exponent,
    or the one the shipped rule makes); `control` (phase, shuffle, white) drives it by that
    surrogate of the series, drawn with `control_seed` (clapview.model.surrogates);
    `series_folder` is where the shipped series come from (None: series_files.series_dir()).
    Condition (x) has no noise, so a beta, a seed or a control is refused for it.
    """

    condition: str
    magnitude: str = "medium"
    c_f: float | None = None
    beta: float | None = None
    seed: int | None = None
    control: str | None = None
    control_seed: int = 0
    motion: RhythmicMotion = CLAP
    series_folder: str | Path | None = None

    def __post_init__(self):
        chosen = conditions.condition(self.condition)
        strength = self.coefficient
        if not np.isfinite(strength) or strength < 0:
            raise ClapviewError(f"c_f must be a finite number >= 0, got {self.c_f}")
        for given, what in ((self.beta, "--beta"), (self.seed, "a series seed"),
                            (self.control, "a control")):
            if given is not None and not chosen.noisy:
                raise ClapviewError(f"condition x has no noise, so {what} does not apply "
                                    "to it")
        if self.beta is not None:
            noise.check_beta(float(self.beta))
        if self.control is not None and self.control not in surrogates.CONTROLS:
            raise ClapviewError(f"{self.control!r} is not a control (one of "
                                f"{', '.join(surrogates.CONTROLS)})")

    @property
    def coefficient(self):
        """c_f: the override, or the named magnitude's (table 1)."""
        return conditions.magnitude(self.magnitude) if self.c_f is None else float(self.c_f)

    @property
    def exponent(self):
        """beta of D_beta(n): the override, or the condition's (None for (x))."""
        return conditions.condition(self.condition).beta if self.beta is None \
            else float(self.beta)

    def series(self):
        """(seed, the series that drives it): D_beta(n) of paper eq. 7-8 from its seed or
        the shipped file (series_files.seeded_series), through its control surrogate where it
        has one; (None, zeros) for (x), where the zeros only set the clap count."""
        beta = self.exponent
        if beta is not None and self.seed is not None:
            seed, series = self.seed, noise.noise_series(beta, self.seed)
        else:
            seed, series = series_files.seeded_series(beta, self.series_folder)
        if self.control is not None:
            series = surrogates.surrogate(series, self.control, self.control_seed)
        return seed, series

    def schedule(self):
        """Its clap schedule: T(n) and A(n) of paper eq. 5-6 for its motion, one series
        driving both where the condition fluctuates both."""
        chosen = replace(conditions.condition(self.condition), beta=self.exponent)
        return clap_schedule(chosen, self.coefficient, self.series()[1], self.motion)

    def animation(self, camera=Camera()):
        """Its StimulusScenes, seen through `camera`."""
        return StimulusScenes(self.schedule(), camera=camera)


def shared_control(condition_id, control):
    """The control a presentation gives to all its conditions (a protocol's, the player's)
    as it applies to one: (x) has no noise to control, so it is shown plain."""
    return control if conditions.condition(condition_id).noisy else None


def animations(shown, camera=Camera()):
    """The StimulusScenes of a frame's views: one stimulus, or the four of 2x2."""
    if len(shown) not in (1, 4):
        raise ClapviewError(f"--quad takes four conditions (ID,ID,ID,ID), got {len(shown)}")
    return [stimulus.animation(camera) for stimulus in shown]
