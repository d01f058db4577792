# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Continuous teach by demonstration: the measured joints of a hand-guided motion, replayed.

**Capture.** :class:`Demonstration` keeps timed samples ``(t s, q rad)`` of the measured
joints, at most one per :data:`SAMPLE_PERIOD_S` (100 Hz; every cycle of a slower FRI
rate), up to :data:`MAX_SAMPLES` (10 min at 100 Hz; one preallocated array of
``MAX_SAMPLES x 8`` float64, 3.8 MB, taken at the first start and reused). A full
demonstration stops taking samples and says so (:attr:`Demonstration.full`).

**Replay.** :func:`demonstration_trajectory` turns samples (from :class:`Demonstration` or
from a recorder bag's ``joint_states``) into the timed points of a joint trajectory for
:meth:`~lwr4_fri_bridge.loop.client.LoopClient.move_trajectory`, with the recorded timing:

* the samples are resampled by linear interpolation on knots every :data:`KNOT_PERIOD_S`
  (10 Hz: a 60 s demonstration is 600 segments, whatever its sample rate), each knot
  with the velocity and acceleration of central differences over its neighbours, so the
  planner's quintic segments follow the demonstration's curvature instead of stopping
  their acceleration at every knot (which would need a jerk of about ``6 a / h``);
* the first and last knots are at rest (the planner's rule);
* if the arm is not at the first sample, a rest-to-rest approach segment comes first,
  timed as a taught waypoint (:func:`~lwr4_fri_bridge.loop.teach.timed_waypoints`, 30 %
  of the speed limits, at least 1 s); the planner checks it with the rest;
* ``speed_scale`` stretches the time (0.5: half as fast).

The planner then checks every sample of the whole trajectory against the joint
position, speed, acceleration and jerk limits before anything moves, and refuses with the
segment, the joint and the time it would need. Pure; :class:`Demonstration` is
thread-safe (one lock, never taken by the control loop).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import threading
from typing import Sequence

from lwr4_fri_bridge.errors import MotionError
from lwr4_fri_bridge.loop.teach import timed_waypoints
from lwr4_fri_bridge.motion.common import check_within, MotionLimits
from lwr4_fri_bridge.robot_types import N_JOINTS
import numpy as np

#: Shortest time between two captured samples, s (100 Hz).
SAMPLE_PERIOD_S = 0.01
#: At most this many samples are captured (10 min at 100 Hz).
MAX_SAMPLES = 60_000
#: Time between two knots of the replayed trajectory, s (10 Hz).
KNOT_PERIOD_S = 0.1
#: The arm is at the first sample (no approach) if no joint is farther from it, rad.
AT_START_RAD = 1e-4
#: Allowed ``speed_scale`` (time stretch of the replay: 0.5 is half as fast).
SPEED_SCALE_RANGE = (0.05, 2.0)


@dataclass(frozen=True)
class DemonstrationTrajectory:
    """
    A demonstration as the arguments of ``move_trajectory``.

    :param points: ``(positions rad, time_from_start s)`` per knot, FRI order
    :param velocities: the knots' velocities, rad/s
    :param accelerations: the knots' accelerations, rad/s^2
    :param approach_s: the time of the approach to the first sample, s (0: none)
    :param samples: how many samples it was made from
    """

    points: list[tuple[tuple[float, ...], float]]
    velocities: list[tuple[float, ...]]
    accelerations: list[tuple[float, ...]]
    approach_s: float
    samples: int

    @property
    def duration_s(self) -> float:
        """Return the whole trajectory's time, approach included, s."""
        return self.points[-1][1]


def demonstration_trajectory(times: Sequence[float], positions: Sequence[Sequence[float]],
                             start: Sequence[float], limits: MotionLimits, *,
                             speed_scale: float = 1.0,
                             knot_period_s: float = KNOT_PERIOD_S) -> DemonstrationTrajectory:
    """
    Return the trajectory that replays timed joint samples from ``start``.

    :param times: the samples' times, s, strictly increasing (any origin)
    :param positions: the samples' joint positions, rad, FRI order
    :param start: where the arm is, rad
    :param limits: the motion limits (positions checked here, the rest by the planner)
    :param speed_scale: time stretch, in :data:`SPEED_SCALE_RANGE` (1: as recorded)
    :param knot_period_s: time between two knots, s
    :raises MotionError: fewer than 2 samples, times not increasing, a bad speed scale
    :raises JointLimitError: a sample outside the joint limits (named with its time)
    """
    t = np.asarray(times, dtype=float)
    try:
        q = np.asarray(positions, dtype=float)
    except ValueError:  # rows of different lengths
        q = np.empty(0)
    if len(t) < 2 or q.shape != (len(t), N_JOINTS):
        raise MotionError(f'a demonstration needs at least 2 samples of {N_JOINTS} joints, '
                          f'got {len(t)}')
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
        raise MotionError('a demonstration sample is not finite')
    if np.any(np.diff(t) <= 0.0):
        k = int(np.argmax(np.diff(t) <= 0.0))
        raise MotionError(f'demonstration times must increase: sample {k + 1} at '
                          f'{t[k + 1] - t[0]:.4f} s follows {t[k] - t[0]:.4f} s')
    lo, hi = SPEED_SCALE_RANGE
    if not lo <= speed_scale <= hi:
        raise MotionError(f'speed scale {speed_scale:g} is outside {lo:g}..{hi:g}')
    for k in (int(np.argmin(q[:, i])) for i in range(N_JOINTS)):
        check_within(q[k], limits.lower, limits.upper, f'demonstration at {t[k] - t[0]:.2f} s')
    for k in (int(np.argmax(q[:, i])) for i in range(N_JOINTS)):
        check_within(q[k], limits.lower, limits.upper, f'demonstration at {t[k] - t[0]:.2f} s')
    t = t - t[0]
    n_knots = max(1, int(round(t[-1] / knot_period_s)))
    h = t[-1] / n_knots
    tk = np.linspace(0.0, t[-1], n_knots + 1)
    qk = np.column_stack([np.interp(tk, t, q[:, i]) for i in range(N_JOINTS)])
    vk = np.zeros_like(qk)
    ak = np.zeros_like(qk)
    vk[1:-1] = (qk[2:] - qk[:-2]) / (2.0 * h)
    ak[1:-1] = (qk[2:] - 2.0 * qk[1:-1] + qk[:-2]) / (h * h)
    scale = float(speed_scale)
    tk = tk / scale
    vk, ak = vk * scale, ak * (scale * scale)
    approach = 0.0
    if float(np.max(np.abs(qk[0] - np.asarray(start, dtype=float)))) > AT_START_RAD:
        approach = timed_waypoints(start, [qk[0]], limits.velocity)[0][1]
    rows = [tuple(float(x) for x in row) for row in qk]
    return DemonstrationTrajectory(
        points=[(row, approach + float(tt)) for row, tt in zip(rows, tk)],
        velocities=[tuple(float(x) for x in row) for row in vk],
        accelerations=[tuple(float(x) for x in row) for row in ak],
        approach_s=approach, samples=len(t))


class Demonstration:
    """
    The captured samples of one continuous demonstration.

    :param max_samples: the bound on the samples kept
    :param period_s: the shortest time between two samples, s
    """

    def __init__(self, max_samples: int = MAX_SAMPLES, period_s: float = SAMPLE_PERIOD_S):
        """Start empty and not capturing."""
        self._lock = threading.Lock()
        self._max = max_samples
        self._period = period_s
        self._data: np.ndarray | None = None
        self._n = 0
        self._due = -math.inf
        self.capturing = False
        self.full = False

    def start(self) -> None:
        """Forget the samples and start capturing."""
        with self._lock:
            if self._data is None:
                self._data = np.empty((self._max, 1 + N_JOINTS))
            self._n, self._due = 0, -math.inf
            self.capturing, self.full = True, False

    def stop(self) -> int:
        """Stop capturing; return how many samples there are."""
        with self._lock:
            self.capturing = False
            return self._n

    def add(self, t_s: float, q: Sequence[float]) -> None:
        """Take a sample at time ``t_s`` (s, increasing) if capturing and one is due."""
        with self._lock:
            if not self.capturing or t_s < self._due:
                return
            if self._n >= self._max:
                self.full, self.capturing = True, False
                return
            row = self._data[self._n]
            row[0] = t_s
            row[1:] = q
            self._n += 1
            # Due again one period after the last due time (100 Hz on average from 4 ms
            # cycles), but never earlier than half a period after this sample.
            self._due = max(self._due + self._period, t_s + 0.5 * self._period)

    @property
    def count(self) -> int:
        """Return how many samples there are."""
        return self._n

    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """Return copies of the samples' times (s) and joint positions (rad, n x 7)."""
        with self._lock:
            if self._data is None:
                return np.empty(0), np.empty((0, N_JOINTS))
            data = self._data[:self._n].copy()
        return data[:, 0], data[:, 1:]

    def duration_s(self) -> float:
        """Return the time from the first sample to the last, s."""
        with self._lock:
            if self._n < 2:
                return 0.0
            return float(self._data[self._n - 1, 0] - self._data[0, 0])
