# SPDX-License-Identifier: Apache-2.0
"""The controller's stamp bookkeeping, without ROS: lockstep pairs and the wall-clock reference."""
import pytest

from friction_servo_ros.core.pairing import (
    MAX_REFERENCE_OFFSET,
    StampPairing,
    before_the_reference,
    reference_at,
    reference_late,
    stale,
)
from friction_servo_ros.core.trajectory import carried

MS = 1_000_000      # ns


def test_a_cycle_comes_when_both_of_one_stamp_are_in_in_either_order():
    pairing = StampPairing()
    pairing.add_state(1 * MS, (0.1, 0.2))
    assert pairing.take(1 * MS, after=-1) is None           # its reference is not in yet
    pairing.add_references([(1 * MS, (1.0, 2.0, 3.0)), (2 * MS, (4.0, 5.0, 6.0))])
    assert pairing.take(1 * MS, after=-1) == ((0.1, 0.2), (1.0, 2.0, 3.0))
    assert pairing.take(2 * MS, after=1 * MS) is None        # reference first, state later
    pairing.add_state(2 * MS, (0.3, 0.4))
    assert pairing.take(2 * MS, after=1 * MS) == ((0.3, 0.4), (4.0, 5.0, 6.0))
    assert not pairing.states and not pairing.references


def test_a_stamp_not_after_the_last_cycle_never_cycles_and_older_ones_are_forgotten():
    pairing = StampPairing()
    pairing.add_references([(k * MS, (float(k), 0.0, 0.0)) for k in range(5)])
    for k in (0, 1, 3):
        pairing.add_state(k * MS, (float(k), 0.0))
    assert pairing.take(3 * MS, after=3 * MS) is None        # already answered: no second cycle
    assert pairing.take(3 * MS, after=2 * MS) == ((3.0, 0.0), (3.0, 0.0, 0.0))
    assert list(pairing.states) == [] and list(pairing.references) == [4 * MS]
    pairing.add_state(5 * MS, (5.0, 0.0))
    pairing.forget_before(5 * MS)
    assert list(pairing.states) == [5 * MS] and not pairing.references


def test_states_without_a_reference_keep_the_newest_up_to_the_limit():
    pairing = StampPairing(limit=3)
    for k in range(6):
        pairing.add_state(k * MS, (float(k), 0.0))
        assert pairing.take(k * MS, after=-1) is None
    assert sorted(pairing.states) == [k * MS for k in (3, 4, 5)]
    pairing.clear_states()
    assert not pairing.states


POINTS = [(10 * MS, (0.0, 1.0, 2.0)), (20 * MS, (0.01, 1.02, 2.0)), (30 * MS, (0.02, 1.04, 2.0))]


@pytest.mark.parametrize("stamp,point", [(25 * MS, 1), (20 * MS, 1), (35 * MS, 2), (5 * MS, 0)],
                         ids=["between", "on-a-point", "after-the-last", "before-the-first"])
def test_a_wall_clock_state_meets_the_last_point_at_or_before_it_carried_to_its_stamp(stamp,
                                                                                    point):
    reference, aligned = reference_at(POINTS, stamp)
    point_ns, values = POINTS[point]
    assert aligned and reference == pytest.approx(carried(values, (stamp - point_ns) / 1e9))


def test_a_point_on_another_clock_is_used_as_it_is():
    far = 30 * MS + round(1e9 * MAX_REFERENCE_OFFSET) + 1
    assert reference_at(POINTS, far) == (POINTS[2][1], False)
    assert reference_at(POINTS, 10 * MS - round(1e9 * MAX_REFERENCE_OFFSET) - 1) == (POINTS[0][1],
                                                                                     False)


CARRY = round(1e9 * MAX_REFERENCE_OFFSET)


@pytest.mark.parametrize("last_cycle,stamp,late", [
    (30 * MS, 30 * MS + 150 * MS, True),        # a stall of 0.15 s after the last point served
    (25 * MS, 30 * MS + CARRY, False),          # within a carry
    (-1, 30 * MS + 150 * MS, False),            # no state answered yet: nothing to lag
    (30 * MS + CARRY + 1 * MS, 30 * MS + 150 * MS, False),   # the points never served this clock
    (10**18, 10**18 + MS, False),               # the points on another clock (trajectory time)
], ids=["after-a-stall", "within-a-carry", "first-state", "not-near-the-last-cycle",
        "another-clock"])
def test_points_lag_a_state_only_behind_it_on_the_clock_of_the_last_cycle(last_cycle, stamp,
                                                                          late):
    assert reference_late(POINTS, stamp, last_cycle) is late


@pytest.mark.parametrize("before,early", [(22 * MS, True), (110 * MS, True), (20_000 * MS, False),
                                          (0, False), (-MS, False)],
                         ids=["22 ms", "0.11 s, after a stall", "another clock", "on the first",
                              "after the first"])
def test_a_state_before_the_reference_is_from_before_the_run_unless_on_another_clock(before,
                                                                                    early):
    assert before_the_reference(POINTS, POINTS[0][0] - before) is early


@pytest.mark.parametrize("age,max_age,is_stale", [
    (2 * MS, 0.01, False), (40 * MS, 0.01, True), (40 * MS, 0.0, False),
    (20_000 * MS, 0.01, False), (-5 * MS, 0.01, False),
], ids=["fresh", "a backlog after a stall", "0: every state answered", "another clock",
        "stamped ahead"])
def test_a_state_older_than_its_limit_is_stale_unless_on_another_clock(age, max_age, is_stale):
    assert stale(age / 1e9, max_age) is is_stale
