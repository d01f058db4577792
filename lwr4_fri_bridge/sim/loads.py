# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
External loads on the simulated arm: scheduled pushes and the in-process API (pure).

A push is a constant joint torque (``--push A3=5.0@3-4``: 5 Nm on joint A3 from 3 s to
4 s of simulator time) or a constant wrench at the flange in the robot base frame
(``--push-wrench FX,FY,FZ,TX,TY,TZ@T0-T1``, N and Nm, ROS order: torques about x, y, z).
:class:`ExternalLoads` sums the pushes active at a time with the constant load set through
:meth:`ExternalLoads.set_constant` (``RobotSimulator.apply_load``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from lwr4_fri_bridge.robot_types import JOINT_NAMES_FRI, N_JOINTS

_ZERO_JOINTS = (0.0,) * N_JOINTS
_ZERO_WRENCH = (0.0,) * 6


class Push(NamedTuple):
    """
    One scheduled load, active in ``[t0_s, t1_s)``.

    :param joint: FRI joint index 0..6 for a joint torque, -1 for a flange wrench
    :param values: one torque (Nm), or the wrench Fx, Fy, Fz, Tx, Ty, Tz (N, Nm, base frame)
    """

    joint: int
    values: tuple[float, ...]
    t0_s: float
    t1_s: float


def _window(text: str, spec: str) -> tuple[str, float, float]:
    head, sep, times = text.rpartition('@')
    t0_text, dash, t1_text = times.partition('-')
    if not sep or not dash:
        raise ValueError(f'{text!r} is not {spec}')
    try:
        t0, t1 = float(t0_text), float(t1_text)
    except ValueError:
        raise ValueError(f'{text!r}: the times are not numbers ({spec})') from None
    if not (math.isfinite(t0) and math.isfinite(t1) and 0.0 <= t0 < t1):
        raise ValueError(f'{text!r}: needs 0 <= T0 < T1 ({spec})')
    return head, t0, t1


def parse_push(text: str) -> Push:
    """
    Parse ``JOINT=NM@T0-T1``, e.g. ``A3=5.0@3-4`` (joint names A1 A2 E1 A3 A4 A5 A6).

    :raises ValueError: not of that form, an unknown joint, a non-finite torque
    """
    spec = 'JOINT=NM@T0-T1, e.g. A3=5.0@3-4'
    head, t0, t1 = _window(text, spec)
    name, eq, torque_text = head.partition('=')
    name = name.strip().upper()
    if not eq or name not in JOINT_NAMES_FRI:
        raise ValueError(f'{text!r}: the joint must be one of {", ".join(JOINT_NAMES_FRI)} '
                         f'({spec})')
    try:
        torque = float(torque_text)
    except ValueError:
        raise ValueError(f'{text!r}: the torque is not a number ({spec})') from None
    if not math.isfinite(torque):
        raise ValueError(f'{text!r}: the torque is not finite')
    return Push(JOINT_NAMES_FRI.index(name), (torque,), t0, t1)


def parse_push_wrench(text: str) -> Push:
    """
    Parse ``FX,FY,FZ,TX,TY,TZ@T0-T1`` (N, Nm; base frame, at the flange).

    :raises ValueError: not six finite numbers and a time window
    """
    spec = 'FX,FY,FZ,TX,TY,TZ@T0-T1, e.g. 0,0,-20,0,0,0@2-3'
    head, t0, t1 = _window(text, spec)
    try:
        values = tuple(float(v) for v in head.split(','))
    except ValueError:
        raise ValueError(f'{text!r}: the wrench is not six numbers ({spec})') from None
    if len(values) != 6 or not all(math.isfinite(v) for v in values):
        raise ValueError(f'{text!r}: the wrench needs six finite numbers ({spec})')
    return Push(-1, values, t0, t1)


class ExternalLoads:
    """
    The external joint torque and flange wrench at a time.

    :param pushes: the scheduled pushes
    """

    def __init__(self, pushes: tuple[Push, ...] = ()) -> None:
        """Start with the schedule and no constant load."""
        self._pushes = tuple(pushes)
        self._torque = _ZERO_JOINTS
        self._wrench = _ZERO_WRENCH

    def set_constant(self, joint_torque: tuple[float, ...] | None = None,
                     wrench: tuple[float, ...] | None = None) -> None:
        """
        Set the constant load applied from now on (None leaves that part as it is).

        :param joint_torque: seven joint torques, Nm (FRI order)
        :param wrench: Fx, Fy, Fz, Tx, Ty, Tz at the flange, base frame, N and Nm
        :raises ValueError: wrong length or not finite
        """
        for name, values, n in (('joint_torque', joint_torque, N_JOINTS), ('wrench', wrench, 6)):
            if values is not None and (len(values) != n
                                       or not all(math.isfinite(v) for v in values)):
                raise ValueError(f'{name} needs {n} finite values, got {values!r}')
        if joint_torque is not None:
            self._torque = tuple(float(v) for v in joint_torque)
        if wrench is not None:
            self._wrench = tuple(float(v) for v in wrench)

    def at(self, time_s: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Return (joint torques, Nm; flange wrench, base frame) acting at ``time_s``."""
        torque, wrench = self._torque, self._wrench
        active = [p for p in self._pushes if p.t0_s <= time_s < p.t1_s]
        if not active:
            return torque, wrench
        tau, w = list(torque), list(wrench)
        for push in active:
            if push.joint >= 0:
                tau[push.joint] += push.values[0]
            else:
                w = [a + b for a, b in zip(w, push.values)]
        return tuple(tau), tuple(w)

    @property
    def active(self) -> bool:
        """Return True if a load is scheduled or set (else :meth:`at` is always zero)."""
        return bool(self._pushes) or any(self._torque) or any(self._wrench)
