# SPDX-License-Identifier: Apache-2.0
"""The command a drive holds between arrivals, and its fade, without ROS."""
import math

import numpy as np
import pytest

from friction_servo_ros.core.command_hold import HeldCommand, decay_factor


def test_each_command_acts_from_its_arrival_until_the_next():
    hold = HeldCommand()
    hold.u = 1.0
    hold.arrive(10.2, 2.0)
    hold.arrive(10.7, 3.0)
    hold.arrive(11.5, 4.0)                      # after the stretch's end: not yet
    pieces = hold.stretches(10.0, 11.0)
    np.testing.assert_allclose(pieces, [(0.2, 1.0), (0.5, 2.0), (0.3, 3.0)])
    assert hold.u == 3.0 and list(hold.arrivals) == [(11.5, 4.0)]
    np.testing.assert_allclose(hold.stretches(11.0, 12.0), [(0.5, 3.0), (0.5, 4.0)])


def test_a_command_that_came_before_the_stretch_is_in_force_from_its_start():
    hold = HeldCommand()
    hold.arrive(9.0, 5.0)
    hold.arrive(9.5, 6.0)
    np.testing.assert_allclose(hold.stretches(10.0, 10.001), [(0.001, 6.0)])
    assert hold.stretches(10.001, 10.001) == []       # nothing to cover


def test_a_held_command_fades_with_its_time_constant_and_holds_without_one():
    hold = HeldCommand()
    hold.u = 2.0
    for _ in range(20):
        hold.fade(1e-3, 0.02)
    assert hold.u == pytest.approx(2.0 * math.exp(-1.0))
    assert decay_factor(1e-3, 0.0) == 1.0
