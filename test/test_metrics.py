# SPDX-License-Identifier: Apache-2.0
"""The last second of a run, on a recording whose samples are not evenly spaced.

A wall-clock bag can have gaps: in one benchmark run the controller answered 176 states in
20 s, and ``experiment`` failed on "zero-size array to reduction operation maximum" where it
should have reported the run. The window's half-sample slack was taken from the first two
samples, so a first gap over twice the window emptied it.
"""
import numpy as np
import pytest

from friction_servo_ros.core.metrics import LAST_WINDOW, last_window, tracking_metrics


@pytest.mark.parametrize("gap", [0.0, 1.0, 2.5, 12.0])
def test_the_last_second_holds_the_last_second_s_samples_after_a_gap_at_the_start(gap):
    t = np.concatenate([[0.0], gap + 0.001 * np.arange(1, 3001)])
    e = np.sin(t)
    window = last_window(t)
    assert window.sum() == round(LAST_WINDOW / 0.001)
    assert np.all(t[window] > t[-1] - LAST_WINDOW)
    figures = tracking_metrics(t, e, e, np.zeros((t.size, 1)))
    assert figures["max_abs_e_last1s"] == pytest.approx(np.abs(e[window]).max())


def test_an_even_grid_keeps_its_window_of_exactly_one_second_of_samples():
    t = np.arange(20001) * 0.001
    assert last_window(t).sum() == 1000
