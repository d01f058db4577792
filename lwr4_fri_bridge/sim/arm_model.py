# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The simulated LWR4+: a stiff joint position servo plus the data a KRC reports (pure).

* **Servo.** Each joint follows its command as a first-order lag with time constant
  ``SERVO_TIME_CONSTANT_S`` (4 ms), discretised exactly per cycle, and stays inside the
  datasheet limits. With the drives off the brakes hold the joints where they are.
* **Cartesian data.** ``msrCartPos`` is the flange pose from
  :func:`lwr4_fri_bridge.kinematics.chain.flange_rows` (the scalar path of
  ``forward_kinematics``) as a 3x4 row-major ``[R|p]`` (translation at 3, 7, 11).
  ``jacobian`` is :func:`~lwr4_fri_bridge.kinematics.jacobian` with its angular rows
  reordered to the wire's X, Y, Z, RZ, RY, RX.
* **Dynamics.** A point-mass model: link ``i`` (moved by joint ``i``) has the mass
  ``LINK_MASSES_KG[i]`` at the midpoint between the origins of DH frames ``i + 1`` and
  ``i + 2`` (the flange for the last link). ``gravity`` is the joint torque that holds the
  arm against gravity (the gradient of the potential energy), ``massMatrix`` is
  ``sum m J_c^T J_c`` plus a reflected rotor inertia on the diagonal, and ``msrJntTrq`` is
  gravity plus a servo term ``K (q_cmd - q_msr)`` (in the impedance strategies of
  :mod:`~lwr4_fri_bridge.sim.impedance`, gravity plus the impedance law's torque). Pose and
  Jacobian are exact every cycle; the model terms are refreshed every 10 ms while the arm
  moves (at 2 rad/s that is at most 0.5 Nm off).
* **Temperatures.** 30 degC plus a slow first-order rise with the square of the torque.

Every value is a tuple that is handed on unchanged (the same object) while it stands still,
so a cycle at rest computes little and the measurement writer repacks little. A moving cycle
can be computed ahead: :meth:`ArmModel.prepare` and :meth:`CommandFrames.prepare`, called
with the command the next cycle will most likely execute (the answer that just arrived),
keep the results of the same pure functions keyed by their inputs; the next cycle takes
them only if its inputs are those, so its numbers are the same either way.
"""

from __future__ import annotations

from collections.abc import Sequence
import math
from typing import NamedTuple

from lwr4_fri_bridge.kinematics import chain
from lwr4_fri_bridge.kinematics.chain import jacobian_rows, link_frames
from lwr4_fri_bridge.kinematics.frames import Frame12, IDENTITY_FRAME, relative_frame
from lwr4_fri_bridge.robot_types import JointLimits, LWR4_LIMITS, N_JOINTS
import numpy as np

#: Time constant of the position servo, s.
SERVO_TIME_CONSTANT_S = 0.004
#: Servo stiffness used for the torque reading, Nm/rad.
SERVO_STIFFNESS_NM_PER_RAD = 2000.0
#: Point masses of the seven links (about 16 kg in all), kg.
LINK_MASSES_KG = (2.7, 2.7, 2.7, 2.7, 2.7, 1.6, 0.3)
#: Reflected rotor inertia added to the mass matrix diagonal, kg m^2.
ROTOR_INERTIA_KGM2 = (0.4, 0.4, 0.3, 0.3, 0.15, 0.05, 0.05)
GRAVITY_M_S2 = 9.81
AMBIENT_TEMPERATURE_C = 30.0
#: Temperature rise at full rated torque, K, and its time constant, s.
TEMPERATURE_RISE_K = 20.0
THERMAL_TIME_CONSTANT_S = 60.0
#: Refresh period of the model terms (gravity, mass matrix) while the arm moves, s.
MODEL_PERIOD_S = 0.01
#: Refresh period of the temperatures, s.
THERMAL_PERIOD_S = 0.1

_LINK_JOINT_MASK = np.triu(np.ones((N_JOINTS, N_JOINTS)))  # joint i moves link j if j >= i
_MASSES = np.array(LINK_MASSES_KG)
_ROTOR = np.diag(ROTOR_INERTIA_KGM2)
_BASE_ORIGIN = np.zeros((1, 3))
_BASE_AXIS = np.array([[0.0, 0.0, 1.0]])

_ZERO_JOINTS = (0.0,) * N_JOINTS


class ArmData(NamedTuple):
    """Everything the measurement reports about the arm, as wire-ready tuples."""

    msr_jnt_pos: tuple[float, ...]
    msr_cart_pos: Frame12
    msr_jnt_trq: tuple[float, ...]
    gravity: tuple[float, ...]
    jacobian: tuple[float, ...]
    mass_matrix: tuple[float, ...]
    temperature: tuple[float, ...]


def wire_jacobian(frames: list[Frame12]) -> tuple[float, ...]:
    """
    Return the flange Jacobian as the wire's 42 floats: rows X, Y, Z, RZ, RY, RX.

    The same numbers as :func:`lwr4_fri_bridge.kinematics.jacobian` (the same products in
    the same order, on the same link frames), without the numpy array that costs a moving
    1 kHz cycle about 40 us on the development VM.

    :param frames: :func:`~lwr4_fri_bridge.kinematics.chain.link_frames` of the joint angles
    """
    f7 = frames[6]
    lin_x, lin_y, lin_z, ang_x, ang_y, ang_z = jacobian_rows(frames, (f7[9], f7[10], f7[11]))
    return tuple(lin_x + lin_y + lin_z + ang_z + ang_y + ang_x)


class CommandFrames:
    """
    The command part of a measurement: the mirror rule in joints and in frames.

    ``cmdJntPos``, ``cmdJntPosFriOffset``, ``cmdCartPos`` and ``cmdCartPosFriOffset``. In
    command mode the base is the position at friStart and the offsets lead from it to the
    KRC's total command (``cmdCartPosFriOffset = inv(pose(base)) pose(command)``); outside it
    the base is the command itself with zero offsets. Poses are flange poses as 12 floats.
    """

    def __init__(self) -> None:
        """Start with nothing computed."""
        self._poses: dict[tuple[float, ...], Frame12] = {}
        self._of: tuple = (None, None)  # (base, command) of the frames below
        self._frames: tuple = ()
        self._next: tuple = (None, None, ())  # (base, command, frames) computed ahead

    def pose(self, q: tuple[float, ...]) -> Frame12:
        """Return the flange pose of ``q`` (cached: commands often repeat)."""
        pose = self._poses.get(q)
        if pose is None:
            if len(self._poses) > 4:
                self._poses.clear()
            pose = self._poses[q] = chain.flange_rows(q)
        return pose

    def of(self, q_cmd: tuple[float, ...], base: tuple[float, ...] | None) -> tuple:
        """
        Return (cmdJntPos, cmdJntPosFriOffset, cmdCartPos, cmdCartPosFriOffset).

        :param q_cmd: the KRC's total joint command, rad
        :param base: the position at friStart in command mode, rad; None outside it
        :return: computed again only when ``base`` is another object or ``q_cmd`` another
            value, else the very same tuples as last time
        """
        of = self._of
        if base is not of[0] or q_cmd != of[1]:
            ahead = self._next
            if base is ahead[0] and q_cmd == ahead[1]:
                self._frames = ahead[2]
            else:
                self._frames = self._compute(q_cmd, base)
            self._of = (base, q_cmd)
        return self._frames

    def prepare(self, q_cmd: tuple[float, ...], base: tuple[float, ...] | None) -> tuple:
        """Compute :meth:`of` ``(q_cmd, base)`` now, for a later call; return it."""
        of, ahead = self._of, self._next
        if base is of[0] and q_cmd == of[1]:
            return self._frames
        if base is not ahead[0] or q_cmd != ahead[1]:
            self._next = ahead = (base, q_cmd, self._compute(q_cmd, base))
        return ahead[2]

    def _compute(self, q_cmd: tuple[float, ...], base: tuple[float, ...] | None) -> tuple:
        if base is None:
            return (q_cmd, _ZERO_JOINTS, self.pose(q_cmd), IDENTITY_FRAME)
        base_pose = self.pose(base)
        return (base, tuple([c - b for c, b in zip(q_cmd, base)]), base_pose,
                relative_frame(base_pose, self.pose(q_cmd)))


def dynamics(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the gravity torques (7,) and the joint mass matrix (7, 7) of the point-mass model.

    :param frames: the link frames, :func:`lwr4_fri_bridge.kinematics.joint_frames` (8, 4, 4)
    """
    return _point_masses(frames[:, :3, 3], frames[:N_JOINTS, :3, 2])


def link_dynamics(frames: list[Frame12]) -> tuple[np.ndarray, np.ndarray]:
    """Return :func:`dynamics` from :func:`link_frames` (no (8, 4, 4) array built first)."""
    f = np.array(frames)
    return _point_masses(np.vstack((_BASE_ORIGIN, f[:, 9:])),
                         np.vstack((_BASE_AXIS, f[:N_JOINTS - 1, 6:9])))


def _point_masses(origins: np.ndarray, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Return gravity and mass matrix from the frame origins and the joint axes.

    :param origins: (8, 3): the base, then frames 1..7, m
    :param axes: (7, 3): joint i turns about the z axis of frame i (0: the base)
    """
    centres = 0.5 * (origins[1:] + np.vstack((origins[2:], origins[-1:])))  # link masses
    lever = centres[None, :, :] - origins[:N_JOINTS, None, :]  # (joint, link, 3)
    ax, ay, az = axes[:, 0:1], axes[:, 1:2], axes[:, 2:3]
    lx, ly, lz = lever[:, :, 0], lever[:, :, 1], lever[:, :, 2]
    # Linear velocity Jacobians of the point masses, one component at a time (no np.cross:
    # it costs more than the whole product on arrays this small).
    jx = (ay * lz - az * ly) * _LINK_JOINT_MASK
    jy = (az * lx - ax * lz) * _LINK_JOINT_MASK
    jz = (ax * ly - ay * lx) * _LINK_JOINT_MASK
    m = _MASSES
    gravity = GRAVITY_M_S2 * (jz @ m)
    mass = (jx * m) @ jx.T + (jy * m) @ jy.T + (jz * m) @ jz.T + _ROTOR
    return gravity, mass


class ArmModel:
    """
    The arm's state, advanced one cycle at a time.

    :param q0: initial joint positions, FRI order, rad (inside the limits)
    :param limits: joint limits the servo stays within
    :param servo_time_constant_s: time constant of the position servo, s
    """

    def __init__(self, q0: Sequence[float], *, limits: JointLimits = LWR4_LIMITS,
                 servo_time_constant_s: float = SERVO_TIME_CONSTANT_S) -> None:
        """Start at rest at ``q0``."""
        q = [float(v) for v in q0]
        if len(q) != N_JOINTS or not all(math.isfinite(v) for v in q):
            raise ValueError(f'initial joints need {N_JOINTS} finite values, got {q0!r}')
        for i, (v, lo, hi) in enumerate(zip(q, limits.lower, limits.upper)):
            if not lo <= v <= hi:
                raise ValueError(f'initial joint {i + 1} at {math.degrees(v):.2f} deg is outside '
                                 f'[{math.degrees(lo):.1f}, {math.degrees(hi):.1f}] deg')
        self._limits = limits
        self._tau = servo_time_constant_s
        self._alpha_for: dict[float, float] = {}
        #: Joint positions, rad (a tuple: a new one only when the arm moved).
        self.q = tuple(q)
        self.temperature = (AMBIENT_TEMPERATURE_C,) * N_JOINTS
        self._clock_s = 0.0
        self._thermal_s = 0.0
        self._kin_q: tuple[float, ...] | None = None
        self._kin: tuple = ()
        self._frames: list[Frame12] = []  # link_frames of _kin_q
        self._model_q: tuple[float, ...] | None = None
        self._model_s = 0.0
        self._model: tuple = ()
        self._torque_inputs: tuple = (None, None, None)  # the q, q_cmd, gravity it is of
        self._settled_on: tuple[float, ...] | None = None  # the command the servo rests at
        self._settled_dt = 0.0
        self._torque: tuple[float, ...] = ()
        # Computed ahead by prepare() (or kept from the last call), keyed by their inputs:
        self._servo_of: tuple = (None, None, 0.0, None)  # (q, q_cmd, dt, next q)
        self._next_kin: tuple = (None, [], ())  # (q, link frames, (pose, Jacobian))
        self._next_model: tuple = (None, ())  # (q, (gravity, mass matrix))
        self._next_torque: tuple = (None, None, None, ())  # (q, q_cmd, gravity, torque)

    def _alpha(self, dt_s: float) -> float:
        alpha = self._alpha_for.get(dt_s)
        if alpha is None:
            alpha = 1.0 - math.exp(-dt_s / self._tau) if self._tau > 0.0 else 1.0
            self._alpha_for[dt_s] = alpha
        return alpha

    def step(self, q_cmd: Sequence[float], dt_s: float, drives_on: bool) -> None:
        """
        Advance the servo by one cycle.

        :param q_cmd: the KRC's total joint command, rad
        :param dt_s: cycle time, s
        :param drives_on: False holds the joints on the brakes
        """
        if not drives_on or (q_cmd == self._settled_on and dt_s == self._settled_dt):
            return
        q = self._servo(q_cmd, dt_s)
        if q != self.q:
            self.q = q
        elif type(q_cmd) is tuple:
            # The lag has converged onto this command (a fixed point): the joints stay
            # where they are until the command changes.
            self._settled_on, self._settled_dt = q_cmd, dt_s

    def _servo(self, q_cmd: Sequence[float], dt_s: float) -> tuple[float, ...]:
        """Return where the servo takes the joints from :attr:`q` in one cycle."""
        memo = self._servo_of
        if memo[0] is self.q and memo[2] == dt_s and q_cmd == memo[1]:
            return memo[3]
        alpha = self._alpha(dt_s)
        lower, upper = self._limits.lower, self._limits.upper
        q = tuple([min(max(q + alpha * (c - q), lo), hi)
                   for q, c, lo, hi in zip(self.q, q_cmd, lower, upper)])
        if type(q_cmd) is tuple:  # a list could change under the memo
            self._servo_of = (self.q, q_cmd, dt_s, q)
        return q

    def prepare(self, q_cmd: tuple[float, ...], dt_s: float) -> ArmData | None:
        """
        Compute now what the next :meth:`step` and :meth:`data` with ``q_cmd`` will use.

        For a cycle that moves with the drives on: the servo's next joints, their pose and
        Jacobian, the model terms if they are due, the torque. Nothing visible changes;
        the next cycle takes these only if its inputs are the same (else it computes).

        :param q_cmd: the command the next cycle will most likely execute, rad
        :param dt_s: cycle time, s
        :return: the data the next cycle will then report (with today's temperatures), or
            None if the servo rests at ``q_cmd`` (nothing to compute)
        """
        if q_cmd == self._settled_on and dt_s == self._settled_dt:
            return None
        q = self._servo(q_cmd, dt_s)
        if q == self.q:
            q = self.q
        frames, (cart, jac_rows) = self._kinematics(q)
        model = self._model
        if q != self._model_q and (self._model_q is None or
                                   self._clock_s + dt_s - self._model_s >= MODEL_PERIOD_S):
            model = self._model_terms(q, frames)
        grav, mass_rows = model
        torque = self._torque_of(q, q_cmd, grav)
        self._next_torque = (q, q_cmd, grav, torque)
        return ArmData(q, cart, torque, grav, jac_rows, mass_rows, self.temperature)

    def _kinematics(self, q: tuple[float, ...]) -> tuple[list[Frame12], tuple]:
        """Return the link frames and (flange pose, wire Jacobian) of ``q``."""
        ahead = self._next_kin
        if ahead[0] is q or (ahead[0] is not None and ahead[0] == q):
            return ahead[1], ahead[2]
        frames = link_frames(q)
        kin = (chain.flange_rows(q), wire_jacobian(frames))
        self._next_kin = (q, frames, kin)
        return frames, kin

    def _model_terms(self, q: tuple[float, ...], frames: list[Frame12]) -> tuple:
        """Return (gravity, mass matrix) of ``q`` as tuples; ``frames`` are its link frames."""
        ahead = self._next_model
        if ahead[0] is not None and ahead[0] == q:
            return ahead[1]
        gravity, mass = link_dynamics(frames)
        model = (tuple(gravity.tolist()), tuple(mass.ravel().tolist()))
        self._next_model = (q, model)
        return model

    def _torque_of(self, q: tuple[float, ...], q_cmd: tuple[float, ...],
                   grav: tuple[float, ...]) -> tuple[float, ...]:
        """Return gravity plus the servo term, clipped to the torque limits, Nm."""
        k = SERVO_STIFFNESS_NM_PER_RAD
        return tuple([min(max(g + k * (c - m), -t), t)
                      for g, c, m, t in zip(grav, q_cmd, q, self._limits.torque)])

    def place(self, q: tuple[float, ...]) -> None:
        """Put the joints at ``q`` (rad): the impedance strategies move the arm themselves."""
        if q != self.q:
            self.q = q
        self._settled_on = None

    def model(self) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
        """Return the flange pose (12), wire Jacobian (42) and mass matrix (49) of the arm now."""
        self._refresh()
        return self._kin[0], self._kin[1], self._model[1]

    def _refresh(self) -> None:
        key = self.q
        if key != self._kin_q:
            self._frames, self._kin = self._kinematics(key)
            self._kin_q = key
        if key != self._model_q and (self._model_q is None
                                     or self._clock_s - self._model_s >= MODEL_PERIOD_S):
            self._model = self._model_terms(key, self._frames)  # the frames of key, above
            self._model_q = key
            self._model_s = self._clock_s

    def data(self, q_cmd: tuple[float, ...], dt_s: float,
             motor: tuple[float, ...] | None = None) -> ArmData:
        """
        Compute the measured data of the current state.

        The pose and the Jacobian are exact every cycle. The model terms (gravity, mass
        matrix) are refreshed every ``MODEL_PERIOD_S`` while the arm moves and the
        temperatures every ``THERMAL_PERIOD_S``, as a KRC's slower model loop would: this
        keeps a moving cycle cheap. What did not change is not recomputed.

        :param q_cmd: the KRC's total joint command, rad (for the servo torque)
        :param dt_s: cycle time, s
        :param motor: the impedance law's joint torque, Nm, instead of the servo term
        """
        key = self.q
        self._clock_s += dt_s
        self._refresh()
        cart, jac_rows = self._kin
        grav, mass_rows = self._model
        inputs = self._torque_inputs
        if motor is not None:
            self._torque = tuple([min(max(g + m, -t), t)
                                  for g, m, t in zip(grav, motor, self._limits.torque)])
            self._torque_inputs = (None, None, None)
        elif key is not inputs[0] or grav is not inputs[2] or q_cmd != inputs[1]:
            ahead = self._next_torque
            if key is ahead[0] and grav is ahead[2] and q_cmd == ahead[1]:
                self._torque = ahead[3]
            else:
                self._torque = self._torque_of(key, q_cmd, grav)
            self._torque_inputs = (key, q_cmd, grav)
        torque = self._torque
        if self._clock_s - self._thermal_s >= THERMAL_PERIOD_S:
            blend = min(1.0, (self._clock_s - self._thermal_s) / THERMAL_TIME_CONSTANT_S)
            self._thermal_s = self._clock_s
            temperature = tuple([
                temp + blend * (AMBIENT_TEMPERATURE_C + TEMPERATURE_RISE_K * (tq / t) ** 2
                                - temp)
                for temp, tq, t in zip(self.temperature, torque, self._limits.torque)])
            if temperature != self.temperature:
                self.temperature = temperature
        return ArmData(key, cart, torque, grav, jac_rows, mass_rows, self.temperature)
