"""The stimulus composer (clapview.stimulus.schedules): what a stimulus is, checked as it is
made, and the series, schedule and animations it makes."""

import dataclasses
import shutil

import numpy as np
import pytest

from clapview.errors import ClapviewError
from clapview.model import noise, surrogates
from clapview.stimulus import motion_library, series_files
from clapview.stimulus.schedules import Stimulus, animations, shared_control


@pytest.mark.parametrize("given, words", [
    ({"condition": "x", "beta": 1.0}, "condition x has no noise, so --beta does not apply"),
    ({"condition": "x", "seed": 3}, "condition x has no noise, so a series seed does not"),
    ({"condition": "x", "control": "phase"}, "condition x has no noise, so a control does"),
    ({"condition": "ii", "c_f": -1.0}, r"c_f must be a finite number >= 0, got -1.0"),
    ({"condition": "ii", "c_f": float("nan")}, "c_f must be a finite number"),
    ({"condition": "ii", "beta": -0.5}, r"beta must be a finite number >= 0, got -0.5"),
    ({"condition": "ii", "control": "fourier"}, "'fourier' is not a control"),
    ({"condition": "xi"}, "xi"),
    ({"condition": "ii", "magnitude": "huge"}, "huge")])
def test_a_stimulus_that_cannot_be_is_refused_as_it_is_made(given, words):
    with pytest.raises(ClapviewError, match=words):
        Stimulus(**given)


def test_condition_x_has_no_noise_and_claps_at_the_averages():
    plain = Stimulus("x", "large")
    seed, series = plain.series()
    assert plain.exponent is None and seed is None
    assert np.array_equal(series, np.zeros(noise.CLAP_COUNT))
    schedule = plain.schedule()
    assert np.all(schedule.periods == schedule.motion.mean_period_s)
    assert np.all(schedule.amplitudes == schedule.motion.mean_amplitude)


def test_the_overrides_replace_the_magnitude_the_exponent_and_the_seed():
    shipped = Stimulus("ii", "large")
    _, entries = series_files.read_manifest(series_files.shipped_dir())
    assert shipped.series()[0] == entries[1.0]["seed"]
    assert np.allclose(shipped.schedule().amplitudes,
                       0.5 * (1 + 0.15 * series_files.load_series(1.0)))
    overridden = Stimulus("ii", c_f=3.0, beta=2.0)
    assert overridden.coefficient == 3.0 and overridden.exponent == 2.0
    assert np.allclose(overridden.schedule().amplitudes,
                       0.5 * (1 + 0.03 * series_files.load_series(2.0)))
    seeded = Stimulus("ii", beta=0.5, seed=2)
    assert seeded.series()[0] == 2
    assert np.array_equal(seeded.series()[1], noise.noise_series(0.5, 2))


def test_a_control_drives_it_by_the_surrogate_of_its_series():
    controlled = Stimulus("ii", "medium", control="phase", control_seed=2)
    made = surrogates.surrogate(series_files.load_series(1.0), "phase", 2)
    assert np.array_equal(controlled.series()[1], made)
    assert np.allclose(controlled.schedule().amplitudes, 0.5 * (1 + 0.106 * made))


def test_a_presentations_control_leaves_condition_x_plain():
    assert shared_control("ii", "shuffle") == "shuffle"
    assert shared_control("x", "shuffle") is None
    assert shared_control("x", None) is None


def test_the_series_come_from_its_folder(tmp_path):
    folder = tmp_path / "series"
    shutil.copytree(series_files.shipped_dir(), folder)
    assert np.array_equal(Stimulus("ii", series_folder=folder).schedule().amplitudes,
                          Stimulus("ii").schedule().amplitudes)
    (folder / "beta1.txt").write_text("# edited\n")
    with pytest.raises(ClapviewError, match=f"{folder / 'beta1.txt'} does not match"):
        Stimulus("ii", series_folder=folder).schedule()


def test_its_motion_is_what_the_schedule_drives():
    wave = motion_library.load("wave")
    schedule = Stimulus("iv", motion=wave).schedule()
    assert schedule.motion is wave
    assert schedule.periods.mean() == pytest.approx(wave.mean_period_s, rel=0.05)


def test_a_frame_holds_one_view_or_four():
    four = animations([Stimulus(c) for c in ("i", "ii", "iii", "x")])
    assert [a.clap_schedule.periods.tolist() for a in four] == [
        Stimulus(c).schedule().periods.tolist() for c in ("i", "ii", "iii", "x")]
    with pytest.raises(ClapviewError, match="--quad takes four conditions"):
        animations([Stimulus("i"), Stimulus("ii")])


def test_a_stimulus_is_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        Stimulus("ii").beta = 1.0
