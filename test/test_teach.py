# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""Teach by demonstration: the waypoint book and the replay timing (pure)."""

import math

from lwr4_fri_bridge.loop.teach import MIN_SEGMENT_S, REPLAY_SPEED_FRACTION, TeachBook, \
    timed_waypoints
from lwr4_fri_bridge.robot_types import LWR4_LIMITS
import pytest

V = LWR4_LIMITS.velocity


def test_book_records_in_order_and_clears():
    """Waypoints come back oldest first, as floats; clear says how many there were."""
    book = TeachBook()
    assert book.record([0, 1, 2, 3, 4, 5, 6]) == 1
    assert book.record((0.5,) * 7) == 2
    assert book.waypoints == [(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0), (0.5,) * 7]
    assert book.clear() == 2 and book.waypoints == []


@pytest.mark.parametrize('bad', [(0.0,) * 6, (0.0,) * 6 + (math.nan,)])
def test_book_refuses_a_bad_waypoint(bad):
    """Six values or a NaN are refused; nothing is recorded."""
    book = TeachBook()
    with pytest.raises(ValueError, match='7 finite'):
        book.record(bad)
    assert book.waypoints == []


def test_segments_take_the_slowest_joint_at_the_replay_speed_or_the_minimum():
    """A long step takes step / (fraction v_max); a short one MIN_SEGMENT_S; times add up."""
    start = (0.0,) * 7
    far = (0.0, 0.0, 0.0, 1.5, 0.0, 0.0, 0.0)
    near = (0.0, 0.0, 0.0, 1.5, 0.01, 0.0, 0.0)
    timed = timed_waypoints(start, [far, near], V)
    t_far = 1.5 / (REPLAY_SPEED_FRACTION * V[3])
    assert timed[0] == (far, pytest.approx(t_far))
    assert timed[1] == (near, pytest.approx(t_far + MIN_SEGMENT_S))
    assert timed_waypoints(start, [], V) == []
