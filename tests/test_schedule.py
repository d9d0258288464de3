import numpy as np
import pytest

from clapview.errors import ClapviewError
from clapview.model import conditions, motion, schedule
from clapview.stimulus import series_files


def all_schedules():
    for c in conditions.CONDITIONS:
        for name, c_f in conditions.MAGNITUDES.items():
            yield c, name, motion.clap_schedule(c, c_f, series_files.series_for(c.beta))


def test_table_1_as_data():
    assert conditions.CONDITION_IDS == ("i", "ii", "iii", "iv", "v", "vi", "vii", "viii", "ix", "x")
    by_id = {c.id: c for c in conditions.CONDITIONS}
    assert (by_id["ii"].beta, by_id["ii"].period_coefficient(7.5),
            by_id["ii"].amplitude_coefficient(7.5)) == (1.0, 0.0, 7.5)
    assert (by_id["vi"].beta, by_id["vi"].period_coefficient(15),
            by_id["vi"].amplitude_coefficient(15)) == (2.0, 15, 0.0)
    assert (by_id["vii"].period_coefficient(10.6), by_id["vii"].amplitude_coefficient(10.6)) == (10.6, 10.6)
    assert by_id["x"].beta is None and by_id["x"].period_coefficient(15) == 0
    assert conditions.MAGNITUDES == {"small": 7.5, "medium": 10.6, "large": 15.0}
    from clapview.experiment import protocol  # the two experiments are their protocols

    exp1, exp2 = protocol.load("exp1"), protocol.load("exp2")
    assert exp2.conditions == ("i", "ii", "iii", "x") and exp2.magnitudes == ("medium",)
    assert exp1.conditions == conditions.CONDITION_IDS and len(exp1.magnitudes) == 3
    assert exp1.presentation_s == exp2.presentation_s == 90 and exp2.revision


@pytest.mark.parametrize("bad", ["xi", "0", ""])
def test_unknown_condition(bad):
    with pytest.raises(ClapviewError, match="unknown condition"):
        conditions.condition(bad)


def test_unknown_magnitude():
    with pytest.raises(ClapviewError, match="unknown magnitude"):
        conditions.magnitude("huge")


def test_every_schedule_sums_to_149_8_s_with_positive_periods_and_amplitudes():
    for c, name, s in all_schedules():
        assert len(s.periods) == 535
        assert s.duration_s == pytest.approx(149.8, abs=1e-9), (c.id, name)
        assert np.all(s.periods > 0) and np.all(s.amplitudes > 0)
        assert np.all(s.periods == 0.28) == (not c.fluctuates_period)
        assert np.all(s.amplitudes == 0.5) == (not c.fluctuates_amplitude)


def test_both_targets_share_one_series():
    c = conditions.condition("viii")
    s = motion.clap_schedule(c, 15.0, series_files.series_for(1.0))
    assert np.allclose((s.periods / 0.28 - 1), (s.amplitudes / 0.5 - 1), atol=1e-12)


def test_non_positive_period_or_amplitude_is_refused():
    series = series_files.series_for(1.0)
    with pytest.raises(ClapviewError, match="period"):
        schedule.clap_periods(series, 100.0)
    with pytest.raises(ClapviewError, match="amplitude"):
        schedule.clap_amplitudes(series, 100.0)


def test_clap_lookup_and_loop():
    periods = np.array([0.3, 0.2, 0.5])
    claps, phase = schedule.clap_at([0.0, 0.29, 0.3, 0.49, 0.5, 0.99, 1.0, 1.35], periods)
    assert claps.tolist() == [0, 0, 1, 1, 2, 2, 0, 1]
    assert np.allclose(phase, [0.0, 0.29, 0.0, 0.19, 0.0, 0.49, 0.0, 0.05])


def test_frame_count_at_75_hz():
    assert schedule.frame_count(149.8, 75) == 11235
    assert schedule.frame_count(149.80000000000004, 75) == 11235
    with pytest.raises(ClapviewError):
        schedule.frame_count(1.0, 0)


def test_wrists_follow_eq_1_to_4_in_every_frame():
    for c, name, s in all_schedules():
        frames = np.arange(schedule.frame_count(s.duration_s, 75))
        m = motion.motion_at(s, motion.frame_times(frames, 75))
        # Independent evaluation of eq. 3-4: a per-frame loop over the clap boundaries.
        starts = np.concatenate(([0.0], np.cumsum(s.periods)))
        n = np.searchsorted(starts, m.times, side="right") - 1
        assert np.array_equal(n, m.claps)
        t_n = m.times - starts[n]
        gap = s.amplitudes[n] / 4 * (np.sin(2 * np.pi * t_n / s.periods[n] - np.pi / 2) + 1)
        z = np.where(gap >= 0.0125, gap, 0.0125)
        w = m.pose.wrists
        assert np.max(np.abs(w[:, 0, 2] - z)) < 1e-12
        assert np.max(np.abs(w[:, 1, 2] + z)) < 1e-12
        assert np.all(w[:, :, 0] == 0.275) and np.all(w[:, :, 1] == -0.686)
        assert np.all(m.t_in_clap >= 0) and np.all(m.t_in_clap < m.periods)
