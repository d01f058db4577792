# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Interface statistics over the last 100 cycles and the quality grade (pure, no I/O).

The definitions follow the spec's section 3.4 (the **[inferred]** ones; KUKA publishes
no formulas):

* a cycle is *answered* if a command reflecting its measurement arrived before the next
  measurement was sent; otherwise it is *missed* (lost or late);
* ``answerRate`` / ``missRate``: answered / missed fraction of the cycles in the window;
* ``latency``: mean time from sending a measurement to receiving its answer (answered
  cycles in the window), seconds;
* ``jitter``: mean absolute deviation of those latencies from their mean, seconds
  (refreshed every ``JITTER_EVERY`` cycles once the window is full);
* ``missCounter``: the absolute number of missed cycles since the interface opened (the
  header's "absolute number of missing answers"), not just the window's.

The grade (our own design; see ``msg_docs/krl_handshake.md``) is the best level whose every
condition holds, latency and jitter measured in cycle times ``T``:

============  ===========  ==============  ==============
grade         answer rate  mean latency    jitter
============  ===========  ==============  ==============
PERFECT       >= 0.98      <= 0.5 T        <= 0.2 T
OK            >= 0.92      <= 0.8 T        <= 0.4 T
BAD           >= 0.70      any             any
UNACCEPTABLE  below, or fewer than 10 cycles observed
============  ===========  ==============  ==============

A grade is reported once the conditions above have held for it for 20 cycles in a row: a
worse grade applies at once, a better one after 20 cycles (hysteresis), so a lucky
stretch of a lossy link does not flash OK.

Why these numbers: a Python remote that answers every packet on a loaded 2-core machine
still misses an answer now and then (a scheduler or GC pause of a few ms costs a few
cycles at 1 ms), so PERFECT allows 2 misses in 100 and OK 8. Losing 20 % of the answers
gives an answer rate near 0.8 (0.72..0.88 for 2 binomial sigmas) and so BAD; with the
hysteresis a 100-cycle window of such a link is graded OK well under 0.1 % of the time.
Losing 30 % or more ends in UNACCEPTABLE, which forces a fallback in command mode.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import compress, repeat
import math
from operator import sub
from typing import NamedTuple

from lwr4_fri_bridge.robot_types import FriQuality

#: Cycles in the statistics window (the header's "last 100 packets").
WINDOW = 100
#: Once the window is full, the jitter is recomputed every this many cycles.
JITTER_EVERY = 10


@dataclass(frozen=True)
class QualityThresholds:
    """
    Limits of the quality grades; latency and jitter as fractions of the cycle time.

    :param perfect_answer_rate: lowest answer rate graded PERFECT
    :param ok_answer_rate: lowest answer rate graded OK
    :param bad_answer_rate: lowest answer rate graded BAD (below: UNACCEPTABLE)
    :param perfect_latency: highest mean latency graded PERFECT, cycles
    :param ok_latency: highest mean latency graded OK, cycles
    :param perfect_jitter: highest jitter graded PERFECT, cycles
    :param ok_jitter: highest jitter graded OK, cycles
    :param min_samples: cycles that must be observed before any grade above UNACCEPTABLE
    :param upgrade_cycles: cycles a better grade must hold before it is reported
    """

    perfect_answer_rate: float = 0.98
    ok_answer_rate: float = 0.92
    bad_answer_rate: float = 0.70
    perfect_latency: float = 0.5
    ok_latency: float = 0.8
    perfect_jitter: float = 0.2
    ok_jitter: float = 0.4
    min_samples: int = 10
    upgrade_cycles: int = 20


DEFAULT_THRESHOLDS = QualityThresholds()
_GRADES = tuple(sorted(FriQuality))  # index = value


def grade_quality(answer_rate: float, latency_s: float, jitter_s: float, cycle_s: float,
                  samples: int, thresholds: QualityThresholds = DEFAULT_THRESHOLDS
                  ) -> FriQuality:
    """
    Grade the link from the window statistics.

    :param answer_rate: answered fraction of the window, 0..1
    :param latency_s: mean latency of the answered cycles, s
    :param jitter_s: mean absolute deviation of those latencies, s
    :param cycle_s: the FRI cycle time, s
    :param samples: cycles in the window so far
    :param thresholds: the grade limits
    :return: the quality grade
    """
    t = thresholds
    if samples < t.min_samples or not answer_rate >= t.bad_answer_rate:
        return FriQuality.UNACCEPTABLE
    if (answer_rate >= t.perfect_answer_rate and latency_s <= t.perfect_latency * cycle_s
            and jitter_s <= t.perfect_jitter * cycle_s):
        return FriQuality.PERFECT
    if (answer_rate >= t.ok_answer_rate and latency_s <= t.ok_latency * cycle_s
            and jitter_s <= t.ok_jitter * cycle_s):
        return FriQuality.OK
    return FriQuality.BAD


class LinkSnapshot(NamedTuple):
    """The statistics as the measurement carries them (``intf.stat``) plus the grade."""

    answer_rate: float
    latency_s: float
    jitter_s: float
    miss_rate: float
    miss_counter: int
    consecutive_misses: int
    samples: int
    quality: FriQuality


class LinkStats:
    """
    Sliding-window statistics of the answers, one :meth:`record` per finished cycle.

    :param cycle_s: the FRI cycle time, s (the grade's time unit)
    :param window: cycles in the window
    :param thresholds: the grade limits
    """

    def __init__(self, cycle_s: float, window: int = WINDOW,
                 thresholds: QualityThresholds = DEFAULT_THRESHOLDS) -> None:
        """Start with an empty window (graded UNACCEPTABLE)."""
        if not cycle_s > 0.0:
            raise ValueError(f'cycle time {cycle_s} s must be positive')
        if window < 1:
            raise ValueError(f'window {window} must hold at least one cycle')
        self._cycle_s = cycle_s
        self._window = window
        self._thresholds = thresholds
        t = thresholds
        # The grade limits in seconds, computed as grade_quality does (so the grades agree).
        self._perfect_latency_s = t.perfect_latency * cycle_s
        self._ok_latency_s = t.ok_latency * cycle_s
        self._perfect_jitter_s = t.perfect_jitter * cycle_s
        self._ok_jitter_s = t.ok_jitter * cycle_s
        self._answered = [False] * window
        self._latency = [0.0] * window
        self._index = 0
        self._samples = 0
        self._n_answered = 0
        self._latency_sum = 0.0
        self._since_resum = 0
        self.miss_counter = 0
        self.answered_total = 0
        self.consecutive_misses = 0
        #: The answered and the missed fraction of the window (0 while it is empty).
        self.answer_rate = 0.0
        self.miss_rate = 0.0
        #: The mean latency of the answered cycles in the window, s.
        self.latency_s = 0.0
        #: The mean absolute deviation of those latencies, s.
        self.jitter_s = 0.0
        self.quality = FriQuality.UNACCEPTABLE
        # Cycles in a row in which the raw grade was at least BAD, OK, PERFECT.
        self._good_runs = [0, 0, 0, 0]

    def record(self, answered: bool, latency_s: float = 0.0) -> FriQuality:
        """
        Add the outcome of one finished cycle and regrade.

        :param answered: an answer reflecting the cycle's measurement arrived in time
        :param latency_s: send-to-answer time of that answer, s (ignored if missed)
        :return: the new grade
        """
        i = self._index
        window = self._window
        if self._samples == window:
            if self._answered[i]:
                self._n_answered -= 1
                self._latency_sum -= self._latency[i]
        else:
            self._samples += 1
        if answered:
            if not 0.0 <= latency_s < math.inf:  # NaN fails every comparison
                raise ValueError(f'latency {latency_s} s must be finite and not negative')
            self._n_answered += 1
            self._latency_sum += latency_s
            self.answered_total += 1
            self.consecutive_misses = 0
        else:
            latency_s = 0.0
            self.miss_counter += 1
            self.consecutive_misses += 1
        self._answered[i] = answered
        self._latency[i] = latency_s
        self._index = i + 1 if i + 1 < window else 0
        self._since_resum += 1
        if self._since_resum >= window:
            # Recompute the running sum now and then so rounding errors cannot pile up.
            self._latency_sum = math.fsum(self._latency)
            self._since_resum = 0
        samples, n = self._samples, self._n_answered
        self.answer_rate = rate = n / samples
        self.miss_rate = 1.0 - rate
        self.latency_s = latency = max(0.0, self._latency_sum / n) if n else 0.0
        if samples < window or self._since_resum % JITTER_EVERY == 0:
            # One pass over the window; a full window changes little in a few cycles, so it
            # is refreshed every JITTER_EVERY cycles to keep a cycle cheap.
            self.jitter_s = self._compute_jitter()
        # The grade as grade_quality gives it, without the call and attribute lookups.
        t, jitter = self._thresholds, self.jitter_s
        if samples < t.min_samples or not rate >= t.bad_answer_rate:
            raw = 0
        elif (rate >= t.perfect_answer_rate and latency <= self._perfect_latency_s
              and jitter <= self._perfect_jitter_s):
            raw = 3
        elif (rate >= t.ok_answer_rate and latency <= self._ok_latency_s
              and jitter <= self._ok_jitter_s):
            raw = 2
        else:
            raw = 1
        self._regrade(raw)
        return self.quality

    def _regrade(self, raw: int) -> None:
        """Report the best grade that the raw grade has met for ``upgrade_cycles`` in a row."""
        runs = self._good_runs
        needed = self._thresholds.upgrade_cycles
        quality = 0
        for level in (1, 2, 3):
            runs[level] = runs[level] + 1 if raw >= level else 0
            if runs[level] >= needed:
                quality = level
        self.quality = _GRADES[quality]

    def _compute_jitter(self) -> float:
        n = self._n_answered
        if n == 0:
            return 0.0
        mean = self._latency_sum / n
        # One C-level pass (compress/map/sum) over the answered cycles of the window.
        answered = compress(self._latency, self._answered)
        return sum(map(abs, map(sub, answered, repeat(mean)))) / n

    @property
    def samples(self) -> int:
        """Return the number of cycles in the window (at most the window size)."""
        return self._samples

    def snapshot(self) -> LinkSnapshot:
        """Return the current statistics as an immutable tuple."""
        return LinkSnapshot(self.answer_rate, self.latency_s, self.jitter_s, self.miss_rate,
                            self.miss_counter, self.consecutive_misses, self._samples,
                            self.quality)
