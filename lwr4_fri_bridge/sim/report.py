# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
What the KRC simulator keeps for later: a latency histogram and the command/cycle record.

Both are bounded per sample and allocation-light, and cheap enough for every cycle: the
histogram has fixed 1 us bins (so percentiles of an hour-long run cost no memory) in a
plain ``array``, the record appends to one typed ``array`` per column; numpy is used only
when the results are read. :class:`Recording` is what ``--record`` writes with
:func:`numpy.savez`.
"""

from __future__ import annotations

from array import array
from dataclasses import dataclass
import math
from typing import NamedTuple

from lwr4_fri_bridge.robot_types import N_JOINTS
import numpy as np

#: ``array`` type codes of the record's numpy dtypes (same sizes, native byte order).
_TYPECODES = {np.int64: 'q', np.uint16: 'H', np.int8: 'b', np.int16: 'h', np.float32: 'f'}


class Histogram:
    """
    A histogram of durations in 1 us bins up to ``max_us`` (longer ones go to the last).

    :param max_us: upper end of the binned range, us
    """

    def __init__(self, max_us: int = 200_000) -> None:
        """Start empty."""
        self._bins = array('q', bytes(8 * (max_us + 1)))
        self._top = max_us
        self.count = 0
        self.total_s = 0.0
        self.max_s = 0.0

    def add(self, seconds: float) -> None:
        """Add one duration, s (negative values count as zero)."""
        seconds = max(0.0, seconds)
        self._bins[min(int(seconds * 1e6), self._top)] += 1
        self.count += 1
        self.total_s += seconds
        if seconds > self.max_s:
            self.max_s = seconds

    def percentile_us(self, fraction: float) -> float:
        """Return the ``fraction`` quantile (0..1) in us, at 1 us resolution (0 if empty)."""
        if self.count == 0:
            return 0.0
        rank = max(1, math.ceil(fraction * self.count))
        index = int(np.searchsorted(np.cumsum(self._counts()), rank))
        return min(float(index), self.max_s * 1e6)

    def mean_us(self) -> float:
        """Return the mean in us (0 if empty)."""
        return self.total_s / self.count * 1e6 if self.count else 0.0

    def mean_abs_deviation_us(self) -> float:
        """Return the mean absolute deviation from the mean in us, from the bins."""
        if self.count == 0:
            return 0.0
        counts = self._counts()
        centres = np.arange(counts.size) + 0.5
        return float(np.dot(counts, np.abs(centres - self.mean_us())) / self.count)

    def _counts(self) -> np.ndarray:
        """Return a copy of the bins as a numpy array."""
        return np.frombuffer(self._bins, dtype=np.int64).copy()

    def summary_us(self) -> dict[str, float]:
        """Return median, p99, p999, max and mean in us."""
        return {'count': self.count, 'median': self.percentile_us(0.5),
                'p99': self.percentile_us(0.99), 'p999': self.percentile_us(0.999),
                'max': self.max_s * 1e6, 'mean': self.mean_us()}


class _Columns:
    """Growable column store: one typed ``array`` per column, numpy arrays on demand."""

    def __init__(self, spec: dict[str, tuple[type, tuple[int, ...]]]) -> None:
        self._spec = spec
        self._columns = {name: array(_TYPECODES[dtype]) for name, (dtype, _) in spec.items()}
        # One bound method per column: append a scalar, extend by a vector.
        self._adders = tuple(self._columns[name].extend if shape else self._columns[name].append
                             for name, (_, shape) in spec.items())
        self.rows = 0

    def append(self, values: tuple) -> None:
        for add, value in zip(self._adders, values):
            add(value)
        self.rows += 1

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: np.frombuffer(self._columns[name], dtype=dtype).reshape((-1,) + shape)
                .copy() for name, (dtype, shape) in self._spec.items()}


_CMD_SPEC = {
    'cmd_time_ns': (np.int64, ()),
    'cmd_send_seq': (np.uint16, ()),
    'cmd_refl_seq': (np.uint16, ()),
    'cmd_jnt_pos': (np.float32, (N_JOINTS,)),
    'cmd_state': (np.int8, ()),
    'cmd_phase': (np.int16, ()),
    'cmd_status': (np.int8, ()),
}
_CYCLE_SPEC = {
    'cycle_time_ns': (np.int64, ()),
    'cycle_seq': (np.uint16, ()),
    'cycle_state': (np.int8, ()),
    'cycle_phase': (np.int16, ()),
    'cycle_quality': (np.int8, ()),
    'cycle_power': (np.uint16, ()),
    'msr_jnt_pos': (np.float32, (N_JOINTS,)),
    'krc_cmd_jnt_pos': (np.float32, (N_JOINTS,)),
}


class CommandRow(NamedTuple):
    """One received command as the record keeps it."""

    time_ns: int
    send_seq: int
    refl_seq: int
    jnt_pos: tuple[float, ...]
    state: int
    phase: int
    status: int


class CycleRow(NamedTuple):
    """One sent measurement as the record keeps it."""

    time_ns: int
    seq: int
    state: int
    phase: int
    quality: int
    power: int
    msr_jnt_pos: tuple[float, ...]
    krc_cmd_jnt_pos: tuple[float, ...]


@dataclass(frozen=True)
class Recording:
    """
    The record of a run: numpy arrays keyed as in the ``.npz`` file.

    Commands (one row per command datagram decoded from the remote, in arrival order):
    ``cmd_time_ns`` (receipt, ns since start), ``cmd_send_seq``, ``cmd_refl_seq``,
    ``cmd_jnt_pos`` (N, 7) float32 exactly as received, ``cmd_state`` and ``cmd_phase``
    (the KRC's FRI state and KRL phase at receipt), ``cmd_status`` (a
    :class:`~lwr4_fri_bridge.sim.krc.CommandStatus` code). Cycles (one row per
    measurement): ``cycle_time_ns``, ``cycle_seq``, ``cycle_state``, ``cycle_phase``,
    ``cycle_quality``, ``cycle_power``, ``msr_jnt_pos`` (M, 7) and ``krc_cmd_jnt_pos``
    (M, 7), the KRC's total joint command of that cycle. ``cycle_s`` is the cycle time.
    """

    arrays: dict[str, np.ndarray]

    def __getitem__(self, key: str) -> np.ndarray:
        """Return one array by its ``.npz`` name."""
        return self.arrays[key]

    def save(self, path: str) -> None:
        """Write the arrays to ``path`` with :func:`numpy.savez`."""
        np.savez(path, **self.arrays)


class Recorder:
    """Collect :class:`CommandRow` and :class:`CycleRow` rows; :meth:`recording` at the end."""

    def __init__(self, cycle_s: float) -> None:
        """Start empty."""
        self._cycle_s = cycle_s
        self._commands = _Columns(_CMD_SPEC)
        self._cycles = _Columns(_CYCLE_SPEC)

    def command(self, row: CommandRow) -> None:
        """Keep one received command."""
        self._commands.append(row)

    def cycle(self, row: CycleRow) -> None:
        """Keep one sent measurement."""
        self._cycles.append(row)

    def recording(self) -> Recording:
        """Return everything so far as numpy arrays."""
        arrays = self._commands.arrays()
        arrays.update(self._cycles.arrays())
        arrays['cycle_s'] = np.array(self._cycle_s)
        return Recording(arrays)
