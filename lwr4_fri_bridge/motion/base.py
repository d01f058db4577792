# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
What the control loop relies on in every motion: the :class:`Motion` protocol.

The loop steps one motion object per FRI cycle and knows it only through this protocol
(joint moves, streams, jogs, LIN, trajectory playback and stops all follow it); what each
kind offers beyond it (``set_target``, ``command``) is used only where the loop built that
kind itself.
"""

from __future__ import annotations

from typing import Protocol

from lwr4_fri_bridge.motion.common import Setpoint


class Motion(Protocol):
    """
    One motion as the control loop drives it, once per FRI cycle.

    ``step()`` never raises: a planning failure inside the cycle stops the motion and is
    kept in :attr:`error`.
    """

    @property
    def can_blend(self) -> bool:
        """Return True if the next motion may start from this one's moving :attr:`setpoint`."""

    @property
    def done(self) -> bool:
        """Return True once the motion is at its goal (or stopped) and at rest."""

    @property
    def setpoint(self) -> Setpoint:
        """Return the setpoint commanded last, rad, rad/s, rad/s^2 (the next motion's start)."""

    @property
    def error(self) -> str:
        """Return why the motion stopped short of its goal ('' if it did not)."""

    def step(self) -> Setpoint:
        """Advance one cycle and return the joint setpoint to command."""

    def stop(self) -> None:
        """Stop time-optimally and jerk-limited from the current state."""

    def set_override(self, override: float) -> None:
        """Apply a speed override in 0.01 .. 1 to the rest of the motion."""
