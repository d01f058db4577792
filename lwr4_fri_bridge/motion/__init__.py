# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Motion generation for the 1 kHz control loop: every commanded stream stays within the limits.

Import every motion name from here (the implementation lives in ``common``, ``base``,
``planner``, ``joint``, ``stream``, ``linear_path``, ``linear``, ``jog``, ``jog_speed``,
``transforms``, ``trajectory``, ``guard`` and ``stream_check`` of this package; ``base`` holds
the state every motion shares and the override policy). No ROS, no sockets: each motion is
an object the control loop steps once per FRI cycle.

**Limits.** :class:`MotionLimits` holds per-joint velocity, acceleration and jerk limits, the
Cartesian (TCP) linear and angular speed/acceleration/jerk limits and the position margins.
``MotionLimits.default()`` takes the datasheet joint speeds and sets acceleration = 2.5 x
velocity per second and jerk = 25 x acceleration per second (0.4 s to full speed, 0.04 s
acceleration ramps); Cartesian 0.5 m/s and 90 deg/s with the same ratios; motions keep 2 deg
from the hard joint limits, the guard 0.3 deg. ``limits.scaled(x)`` applies a speed override
``x`` in 0.01 .. 1: velocity x ``x``, acceleration x ``x**2``, jerk x ``x**3``, which plays the
same motion ``1/x`` times slower and so keeps its path. Bad values raise ValueError.

**The per-cycle protocol.** Every motion is built with the limits, the cycle time ``dt`` (the
FRI cycle, 1 ms .. 100 ms, fixed for the motion: the KRC interpolates on its own clock, so
jitter of the measured period must not change the command) and a start: a
:class:`Setpoint` ``(q, v, a)`` (joint position rad, velocity rad/s, acceleration rad/s^2)
or a joint vector at rest. Then, once per cycle::

    sp = motion.step()          # -> Setpoint; send sp.q (through the CommandGuard)
    motion.done                 # True once at the goal (or stopped) and at rest
    motion.state                # MotionState.MOVING / STOPPING / FINISHED
    motion.setpoint             # the last Setpoint (start the next motion from it)
    motion.set_override(x)      # any time: the rest is re-timed smoothly from the state
    motion.stop()               # any time: time-optimal jerk-limited stop, 100 % limits

:class:`~lwr4_fri_bridge.motion.base.Motion` states as a protocol what of this the control
loop relies on.

``motion.can_blend`` says whether a new motion may start from a *moving* ``setpoint``:
True for the Ruckig-driven joint motions (their ``v``/``a`` are the exact derivatives of the
commanded curve, so the next motion continues it without a jump in position, velocity or
acceleration); False for :class:`LinearMotion` and :class:`CartesianJog` (stop them, wait
for ``done``, start from rest). Nothing raises inside ``step()``: a planning failure in the
cycle stops the motion and is kept in ``motion.error``.

**Motions.**

- :class:`JointMotion` ``(limits, dt, start, target=None, *, override=1.0, speed=None)``:
  point-to-point joint move, all joints phase-synchronised; ``set_target(q)`` at any time
  re-plans from the current state (a blend, no stop). Targets outside the joint range minus
  the margin raise JointLimitError. PTP Cartesian goals (``move_pose``) are an IK at the goal
  (``kinematics.inverse_kinematics(pose, q_now, tool=...)``, nearest branch) and then this.
- :class:`JointStream` ``(limits, dt, start, *, override=1.0, timeout_s=0.1)``: follows
  ``set_target(q)`` called every few ms (MoveIt Servo, 30-200 Hz): the command runs one stream
  period behind the targets on a reference through them and corrects the error with a
  Ruckig plan to zero (exact limits, no oscillation); targets are clamped into the range.
- :class:`StopMotion` ``(limits, dt, start)``: a stop from any state;
  ``final_position`` is where it ends (plan a LIN from there while it runs).
- LIN: :meth:`LinearPath.plan` ``(limits, start, goal, *, tool=None, elbow=None,
  elbow_goal=None, linear_speed=None, angular_speed=None)`` plans and validates the path
  (reach, joint range, singularities, joint speed/acceleration/jerk via path slow-down) and
  raises UnreachableError / JointLimitError / MotionError with the place and the reason, or
  ValueError for bad input, before anything moves; it must start at rest. ``elbow_goal`` lets
  the elbow turn along the path; :func:`plan_linear_path` holds the elbow when it can and
  otherwise picks the nearest goal elbow angle whose whole path validates. A
  :class:`LinearPath` is plain data (it pickles); :class:`LinearMotion` ``(path, dt, *,
  override=1.0)`` plays it, and :func:`plan_linear` ``(limits, dt, start, goal, *, tool,
  override)`` does both.
- :class:`JointJog` ``(limits, dt, start, *, override=1.0, timeout_s=0.1)``: ``command(v)``
  sets joint speeds and refreshes the dead-man; silence for ``timeout_s`` stops it.
- :class:`CartesianJog` ``(limits, dt, start, *, frame='base'|'tool', tool=None,
  override=1.0, timeout_s=0.1, elbow=None)``: ``command(twist)`` with the same dead-man;
  each cycle the IK nearest the last command (the elbow moves; ``elbow=`` holds it); ramps
  fitted to the joint limits, slows down near singularities, limits and the edge of the
  workspace (``jog_speed``), halts (``blocked``, ``last_halt``) rather than break them.
  A joint jog held at the end of its range says so in ``JointJog.blocked``.
- Step jogs: :func:`joint_step` ``(limits, dt, start, increment, *, speed, override=1.0)``
  -> JointMotion; :func:`cartesian_step` ``(limits, dt, start, translation_m, rotation_rad,
  *, frame, tool, speed, angular_speed, override)`` -> LinearMotion (its path alone:
  :func:`cartesian_step_path`).

**The guard.** :class:`~lwr4_fri_bridge.motion.guard.CommandGuard` ``(limits, dt)`` checks every
outgoing command: ``q_safe, result = guard.check(q)``; ``guard.reset(q)`` on every state
change. See :mod:`lwr4_fri_bridge.motion.guard`; the offline checks of a recorded stream that
the tests use are in :mod:`lwr4_fri_bridge.motion.stream_check`
(:func:`~lwr4_fri_bridge.motion.stream_check.quantisation_tolerance`,
:func:`~lwr4_fri_bridge.motion.stream_check.stream_violations`).

Typical control-loop use::

    limits = MotionLimits.default()
    guard = CommandGuard(limits, dt)
    guard.reset(q_krc)                                  # entering command mode
    motion = JointMotion(limits, dt, q_krc, q_goal)     # starts exactly at the KRC command
    while True:                                         # once per FRI cycle
        sp = motion.step()
        q_cmd, result = guard.check(sp.q)               # never beyond a limit
        if not result.ok:
            log(result.message)                         # NONE: unchanged; else what fired
        if guard.holding and guard.at_rest:             # the guard braked to a stop itself
            guard.reset(guard.position)                 # resume from there, at rest:
            motion = JointMotion(limits, dt, guard.position)
        send(q_cmd)

A new goal while something moves: ``motion.set_target(q)`` on a JointMotion (a blend), or
``JointMotion(limits, dt, motion.setpoint, q)`` if ``motion.can_blend``; otherwise
``motion.stop()`` and start the next one once ``motion.done``.
"""

from lwr4_fri_bridge.motion.base import Motion
from lwr4_fri_bridge.motion.common import MotionLimits, MotionState, Setpoint
from lwr4_fri_bridge.motion.guard import CommandGuard, GuardResult, GuardRule
from lwr4_fri_bridge.motion.jog import CartesianJog, JointJog
from lwr4_fri_bridge.motion.joint import joint_step, JointMotion, StopMotion
from lwr4_fri_bridge.motion.linear import cartesian_step, LinearMotion, plan_linear
from lwr4_fri_bridge.motion.linear_path import cartesian_step_path, LinearPath, plan_linear_path
from lwr4_fri_bridge.motion.stream import JointStream
from lwr4_fri_bridge.motion.stream_check import quantisation_tolerance, stream_violations

#: Every motion class (for isinstance checks in the control loop).
MOTION_TYPES = (JointMotion, JointStream, StopMotion, JointJog, CartesianJog, LinearMotion)

__all__ = [
    'CartesianJog', 'CommandGuard', 'GuardResult', 'GuardRule', 'JointJog', 'JointMotion',
    'JointStream', 'LinearMotion', 'LinearPath', 'MOTION_TYPES', 'Motion', 'MotionLimits',
    'MotionState', 'Setpoint', 'StopMotion', 'cartesian_step', 'cartesian_step_path',
    'joint_step', 'plan_linear', 'plan_linear_path', 'quantisation_tolerance',
    'stream_violations',
]
