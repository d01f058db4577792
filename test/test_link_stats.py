# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""Window statistics and quality grading of the simulated KRC (pure, no sockets)."""

import random

from lwr4_fri_bridge.robot_types import FriQuality
from lwr4_fri_bridge.sim.link_stats import grade_quality, LinkStats, QualityThresholds, WINDOW
import pytest

T = 0.001  # 1 ms cycle


def _fill(stats: LinkStats, pattern, latency_s: float = 100e-6) -> None:
    for answered in pattern:
        stats.record(answered, latency_s)


def test_empty_window_is_unacceptable():
    """Before any cycle the link is UNACCEPTABLE with zero rates."""
    stats = LinkStats(T)
    snap = stats.snapshot()
    assert snap.quality == FriQuality.UNACCEPTABLE
    assert (snap.answer_rate, snap.miss_rate, snap.latency_s, snap.jitter_s) == (0, 0, 0, 0)
    assert snap.miss_counter == 0 and snap.samples == 0


def test_grade_rises_only_after_samples_and_hysteresis():
    """The 10th cycle makes the raw grade PERFECT; it is reported from the 29th on."""
    stats = LinkStats(T)
    _fill(stats, [True] * 28)
    assert stats.quality == FriQuality.UNACCEPTABLE
    assert stats.record(True, 100e-6) == FriQuality.PERFECT


def test_worse_grade_applies_at_once_better_after_twenty_cycles():
    """A drop is immediate; a better grade is reported 20 cycles after it is met."""
    stats = LinkStats(T)
    _fill(stats, [True] * (WINDOW + 20))
    assert stats.quality == FriQuality.PERFECT
    _fill(stats, [False] * 9)
    assert stats.quality == FriQuality.BAD  # answer rate 0.91
    # The first miss leaves the window 92 cycles later (rate 0.92, OK) ...
    _fill(stats, [True] * 92)
    assert stats.answer_rate == pytest.approx(0.92)
    assert stats.quality == FriQuality.BAD
    # ... and OK is reported once it has held for 20 cycles.
    _fill(stats, [True] * 18)
    assert stats.quality == FriQuality.BAD
    stats.record(True, 100e-6)
    assert stats.quality == FriQuality.OK


def test_latency_mean_and_jitter_are_the_mean_absolute_deviation():
    """Latency is the mean of answered cycles, jitter their mean absolute deviation."""
    stats = LinkStats(T)
    for latency in (100e-6, 300e-6, 100e-6, 300e-6):
        stats.record(True, latency)
    stats.record(False)
    assert stats.latency_s == pytest.approx(200e-6)
    assert stats.jitter_s == pytest.approx(100e-6)
    assert stats.answer_rate == pytest.approx(0.8)
    assert stats.miss_rate == pytest.approx(0.2)


def test_window_slides_over_the_last_100_cycles():
    """Old cycles leave the window; the miss counter stays absolute."""
    stats = LinkStats(T)
    _fill(stats, [False] * 50)
    _fill(stats, [True] * WINDOW)
    assert stats.samples == WINDOW
    assert stats.answer_rate == 1.0
    _fill(stats, [True] * 20)  # the upgrade hysteresis
    assert stats.miss_counter == 50
    assert stats.quality == FriQuality.PERFECT
    _fill(stats, [False] * 20)
    assert stats.answer_rate == pytest.approx(0.8)
    assert stats.miss_counter == 70
    assert stats.consecutive_misses == 20
    assert stats.quality == FriQuality.BAD


def test_consecutive_misses_reset_on_an_answer():
    """An answer ends a run of misses."""
    stats = LinkStats(T)
    _fill(stats, [False, False, True, False])
    assert stats.consecutive_misses == 1
    assert stats.answered_total == 1


def test_twenty_percent_loss_never_grades_ok():
    """Losing 20 % of the answers at random keeps the grade at BAD or worse."""
    rng = random.Random(7)
    stats = LinkStats(T)
    _fill(stats, [True] * WINDOW)
    grades = set()
    for i in range(5000):
        stats.record(rng.random() >= 0.2, 100e-6)
        if i >= WINDOW:  # the window holds only lossy cycles from here on
            grades.add(stats.quality)
    assert stats.quality <= FriQuality.BAD
    assert max(grades) <= FriQuality.BAD, grades


def test_rare_misses_of_a_busy_python_remote_stay_ok():
    """A remote that misses one answer in 100 now and then stays PERFECT or OK."""
    rng = random.Random(3)
    stats = LinkStats(T)
    worst = FriQuality.PERFECT
    for i in range(5000):
        latency = rng.choice((60e-6, 80e-6, 120e-6, 400e-6))
        stats.record(rng.random() >= 0.01, latency)
        if i >= 30:
            worst = min(worst, stats.quality)
    assert worst >= FriQuality.OK


def test_a_stall_of_a_few_cycles_keeps_ok():
    """Five missed cycles in a row (a 5 ms pause) still grade OK, not BAD."""
    stats = LinkStats(T)
    _fill(stats, [True] * (WINDOW + 20))
    _fill(stats, [False] * 5)
    assert stats.quality == FriQuality.OK


@pytest.mark.parametrize('rate, latency, jitter, expected', [
    (1.0, 0.1, 0.05, FriQuality.PERFECT),
    (0.98, 0.5, 0.2, FriQuality.PERFECT),
    (0.97, 0.1, 0.05, FriQuality.OK),
    (1.0, 0.6, 0.05, FriQuality.OK),
    (1.0, 0.1, 0.3, FriQuality.OK),
    (0.92, 0.8, 0.4, FriQuality.OK),
    (0.91, 0.1, 0.05, FriQuality.BAD),
    (1.0, 0.9, 0.05, FriQuality.BAD),
    (1.0, 0.1, 0.5, FriQuality.BAD),
    (0.70, 0.1, 0.05, FriQuality.BAD),
    (0.69, 0.1, 0.05, FriQuality.UNACCEPTABLE),
])
def test_grade_table(rate, latency, jitter, expected):
    """The documented thresholds, latency and jitter in cycle times."""
    cycle = 0.004
    assert grade_quality(rate, latency * cycle, jitter * cycle, cycle, WINDOW) == expected


def test_custom_thresholds_and_min_samples():
    """Thresholds are configurable."""
    strict = QualityThresholds(perfect_answer_rate=1.0, min_samples=1, upgrade_cycles=1)
    assert grade_quality(0.99, 0.0, 0.0, T, 1, strict) == FriQuality.OK
    assert grade_quality(1.0, 0.0, 0.0, T, 0, strict) == FriQuality.UNACCEPTABLE


def test_invalid_arguments():
    """Bad cycle times, windows and latencies raise ValueError."""
    with pytest.raises(ValueError, match='cycle'):
        LinkStats(0.0)
    with pytest.raises(ValueError, match='window'):
        LinkStats(T, window=0)
    with pytest.raises(ValueError, match='latency'):
        LinkStats(T).record(True, float('nan'))
