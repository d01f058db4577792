# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
What the control loop relies on in every motion: the :class:`Motion` protocol.

The loop steps one motion object per FRI cycle and knows it only through this protocol
(joint moves, streams, jogs, LIN, trajectory playback and stops all follow it); what each
kind offers beyond it (``set_target``, ``command``) is used only where the loop built that
kind itself.

:class:`MotionBase` (below the protocol) holds the public state the motions share and writes
the override-tightening policy once; every motion class derives from it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from lwr4_fri_bridge.motion.common import (check_dt, check_override, MotionLimits, MotionState,
                                           Setpoint)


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

    @property
    def blocked(self) -> str:
        """Return why a commanded motion cannot move on (a jog at a limit), else ''."""

    def step(self) -> Setpoint:
        """Advance one cycle and return the joint setpoint to command."""

    def stop(self) -> None:
        """Stop time-optimally and jerk-limited from the current state."""

    def set_override(self, override: float) -> None:
        """Apply a speed override in 0.01 .. 1 to the rest of the motion."""


# --- shared motion state ---

#: Cycles between tries of the new acceleration and jerk limits after an override decrease.
TIGHTEN_EVERY = 10


class MotionBase:
    """
    The public state every motion shares, and the override-tightening policy.

    Public state (what the control loop reads every cycle): :attr:`limits` (at 100 %
    override), :attr:`dt` (s), :attr:`state`, :attr:`done`, :attr:`setpoint` (the last
    commanded state, held in ``_q``, ``_v``, ``_a`` unless a subclass overrides it),
    :attr:`override`, :attr:`error` (why the motion stopped on its own, else ``''``) and
    :attr:`can_blend`.

    Override policy (:meth:`_take_override` and :meth:`_tighten_tick`): a new override lowers
    or raises the speed limit at once. A *lower* one while the motion moves keeps the
    acceleration and jerk limits of the old one (``_x_aj`` is the override they belong to):
    braking to the new speed with the new, smaller ones could take seconds and overshoot far.
    Every :data:`TIGHTEN_EVERY` cycles the motion tries the new ones: once its state is within
    the new limits (:meth:`_fits_override`) and a plan with them works
    (:meth:`_replan_tightened`) they take over; otherwise the running plan continues. A higher
    override, or any change at rest, takes all the new limits at once.

    :param limits: motion limits at 100 % override
    :param dt: cycle time, s (1 ms .. 100 ms)
    :param override: speed override, 0.01 .. 1
    :raises ValueError: on malformed arguments
    """

    #: Whether a new motion may start from this one's setpoint while it moves (its ``v`` and
    #: ``a`` are exact derivatives of the commanded curve). Otherwise stop it first.
    can_blend = False

    #: Why the motion cannot move although commanded (jogs set it), else ''.
    blocked = ''

    _q: Sequence[float]
    _v: Sequence[float]
    _a: Sequence[float]

    def __init__(self, limits: MotionLimits, dt: float, override: float = 1.0) -> None:
        """Check and keep the limits, the cycle time and the override."""
        if not isinstance(limits, MotionLimits):
            raise ValueError(f'limits must be a MotionLimits, got {limits!r}')
        self.limits = limits
        self.dt = check_dt(dt)
        self._override = check_override(override)
        #: Override whose acceleration and jerk limits are in effect (see the class docstring).
        self._x_aj = self._override
        self._tighten_in = 0  # cycles to the next try of the new limits (0: nothing to do)
        self.state = MotionState.FINISHED
        #: Why the motion stopped on its own (a planning error in the cycle), else ''.
        self.error = ''

    @property
    def setpoint(self) -> Setpoint:
        """Return the state commanded last (the start state before the first step)."""
        return Setpoint(self._q, self._v, self._a)

    @property
    def done(self) -> bool:
        """Return True once the motion has reached its goal (or stopped) and is at rest."""
        return self.state is MotionState.FINISHED

    @property
    def override(self) -> float:
        """Return the speed override in effect, 0.01 .. 1."""
        return self._override

    # -- the override policy -------------------------------------------------------------

    def _take_override(self, override: float, moving: bool) -> bool:
        """
        Make ``override`` the one in effect; return False if it is the one already.

        :param override: 0.01 .. 1
        :param moving: whether the motion moves (a lower override then tightens later)
        :raises ValueError: outside that range
        """
        x = check_override(override)
        if x == self._override:
            return False
        lowered = moving and x < self._override
        self._override = x
        self._rescale()
        if lowered:
            self._tighten_in = TIGHTEN_EVERY
        else:
            self._tighten_in = 0
            self._use_aj(x)
        return True

    def _tighten_tick(self) -> None:
        """Count one cycle while a tightening waits; when due, try the new limits."""
        self._tighten_in -= 1
        if self._tighten_in:
            return
        self._tighten_in = TIGHTEN_EVERY
        if not self._fits_override():
            return  # still faster or accelerating harder than the new limits allow: wait
        old = self._x_aj
        self._tighten_in = 0
        self._use_aj(self._override)
        if not self._replan_tightened():
            self._use_aj(old)  # the running plan continues
            self._tighten_in = TIGHTEN_EVERY

    # -- for subclasses ------------------------------------------------------------------

    def _rescale(self) -> None:
        """Recompute what depends on the override, right after it changed. Overridden."""

    def _use_aj(self, x: float) -> None:
        """Put the acceleration and jerk limits of override ``x`` in effect. Extended."""
        self._x_aj = x

    def _fits_override(self) -> bool:
        """Return True if the current state is within the new override's limits."""
        raise NotImplementedError

    def _replan_tightened(self) -> bool:
        """Re-plan with the new limits; return False (and keep the running plan) if it fails."""
        raise NotImplementedError
