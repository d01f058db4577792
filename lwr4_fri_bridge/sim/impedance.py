# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The impedance strategies of the simulated arm: a mass-spring-damper on the joints (pure).

This is our model [inferred], not KUKA's controller (``shared/fri/IMPEDANCE_MODES.md``
3.4). Gravity is compensated by the motion kernel, so it does not appear. With ``M`` the
arm's joint mass matrix (:mod:`~lwr4_fri_bridge.sim.arm_model`), ``tau_ext`` the external
joint torque and ``b`` a viscous joint friction:

* **Joint impedance (strategy 30):** ``M qdd = k (q_d - q) - (2 d sqrt(max(k, k_f) m_i) +
  b) qd + addJntTrq + tau_ext`` per joint (``m_i`` the mass matrix diagonal, ``d`` the
  damping ratio, ``k_f`` :data:`DAMPING_FLOOR_STIFFNESS`: at zero stiffness the arm floats
  but coasts to rest within a fraction of a second). A constant ``tau_ext`` deflects joint
  ``i`` by ``tau_ext / k`` at rest.
* **Cartesian impedance (strategy 20):** ``M qdd = J^T (K e + F_FRI + F_ext) - (J^T D J +
  b) qd + N k_null (q_null - q) + tau_ext`` with ``e`` the flange's position and rotation
  (axis-angle) error to ``cartPos``, ``K`` the Cartesian stiffness, ``D = 2 d sqrt(K m_c)``
  (``m_c``: :data:`CARTESIAN_MASS`), ``N`` the null-space projector of ``J^T`` and a weak
  joint spring ``k_null`` that keeps the elbow from drifting without changing the
  Cartesian statics. A constant wrench ``F`` deflects the flange by ``F / K`` at rest.

One step is linearly implicit Euler, ``(M + dt D_q + dt^2 K_q) v' = M v + dt tau`` (``tau``
without the damping term), ``q' = q + dt v'``: stable for any stiffness at 1-100 ms, with
the rest positions of the continuous model. Joints stop at their limits.
"""

from __future__ import annotations

import math
from typing import Sequence

from lwr4_fri_bridge.robot_types import JointLimits, N_JOINTS
import numpy as np

#: Viscous joint friction, Nm s/rad: what stops an arm that floats at zero stiffness.
JOINT_FRICTION_NMS_PER_RAD = 8.0
#: The damping of a joint is that of at least this stiffness, Nm/rad.
DAMPING_FLOOR_STIFFNESS = 50.0
#: Effective Cartesian masses for the damping law, kg (x, y, z) and kg m^2 (rx, ry, rz).
CARTESIAN_MASS = (8.0, 8.0, 8.0, 0.3, 0.3, 0.3)
#: Null-space joint stiffness in Cartesian impedance, Nm/rad.
NULL_SPACE_STIFFNESS_NM_PER_RAD = 10.0
#: Wire Jacobian rows X, Y, Z, RZ, RY, RX -> x, y, z, rx, ry, rz.
_ROWS = [0, 1, 2, 5, 4, 3]
_FRICTION = np.full(N_JOINTS, JOINT_FRICTION_NMS_PER_RAD)
_CART_MASS = np.array(CARTESIAN_MASS)


def rotation_error(target: Sequence[float], actual: Sequence[float]) -> np.ndarray:
    """
    Return the axis-angle vector (base frame, rad) that turns ``actual`` into ``target``.

    :param target: 3x4 row-major frame (only the rotation is used)
    :param actual: 3x4 row-major frame
    """
    rd = np.array(target, dtype=float).reshape(3, 4)[:, :3]
    ra = np.array(actual, dtype=float).reshape(3, 4)[:, :3]
    r = rd @ ra.T
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    s = 0.5 * float(np.linalg.norm(axis))
    c = max(-1.0, min(1.0, 0.5 * (float(np.trace(r)) - 1.0)))
    angle = math.atan2(s, c)
    if s < 1e-9:
        return np.zeros(3) if c > 0.0 else _half_turn(r)
    return axis * (angle / (2.0 * s))


def _half_turn(r: np.ndarray) -> np.ndarray:
    """Axis-angle of a rotation by pi (the antisymmetric part vanishes)."""
    k = int(np.argmax(np.diag(r)))
    axis = r[:, k] + np.eye(3)[k]
    return axis / np.linalg.norm(axis) * math.pi


def wrench_jacobian(jacobian_wire: Sequence[float]) -> np.ndarray:
    """Return the (6, 7) flange Jacobian with rows x, y, z, rx, ry, rz from the wire's 42."""
    return np.array(jacobian_wire, dtype=float).reshape(6, N_JOINTS)[_ROWS]


class ImpedanceDrive:
    """
    Joint velocities and one implicit step of the impedance laws.

    :param limits: joint position limits the arm stops at
    """

    def __init__(self, limits: JointLimits) -> None:
        """Start at rest."""
        self._lower = np.array(limits.lower)
        self._upper = np.array(limits.upper)
        #: Joint velocities, rad/s.
        self.v = np.zeros(N_JOINTS)
        #: The joint torque the impedance law commanded last (without gravity), Nm.
        self.motor = (0.0,) * N_JOINTS

    def rest(self) -> None:
        """Stop (drives off, or the position servo took over)."""
        self.v = np.zeros(N_JOINTS)
        self.motor = (0.0,) * N_JOINTS

    def joint_step(self, q: Sequence[float], mass: Sequence[float], dt: float, *,
                   q_d: Sequence[float], stiffness: Sequence[float], damping: Sequence[float],
                   torque: Sequence[float], tau_ext: Sequence[float]) -> tuple[float, ...]:
        """
        Advance joint impedance by ``dt`` s; return the new joint positions, rad.

        :param mass: the 7x7 mass matrix, 49 floats row-major
        :param q_d: the set-point, rad; ``stiffness`` Nm/rad; ``damping`` 0..1;
            ``torque`` the additional torque, Nm; ``tau_ext`` the external torque, Nm
        """
        qa = np.array(q, dtype=float)
        m = np.array(mass, dtype=float).reshape(N_JOINTS, N_JOINTS)
        k = np.maximum(np.array(stiffness, dtype=float), 0.0)
        c = (2.0 * np.array(damping, dtype=float)
             * np.sqrt(np.maximum(k, DAMPING_FLOOR_STIFFNESS) * np.diag(m)) + _FRICTION)
        spring = k * (np.array(q_d, dtype=float) - qa) + np.array(torque, dtype=float)
        self.motor = tuple((spring - c * self.v).tolist())
        return self._advance(qa, m, np.diag(k), np.diag(c), spring + np.array(tau_ext), dt)

    def cartesian_step(self, q: Sequence[float], mass: Sequence[float], dt: float, *,
                       pose: Sequence[float], jacobian_wire: Sequence[float],
                       x_d: Sequence[float], stiffness: Sequence[float],
                       damping: Sequence[float], wrench: Sequence[float],
                       q_null: Sequence[float], tau_ext: Sequence[float]) -> tuple[float, ...]:
        """
        Advance Cartesian impedance by ``dt`` s; return the new joint positions, rad.

        :param pose: the flange pose now (3x4); ``x_d`` the set-point frame (3x4)
        :param stiffness: x, y, z, rx, ry, rz (N/m, Nm/rad); ``damping`` 0..1 (same order)
        :param wrench: the additional wrench Fx, Fy, Fz, Tx, Ty, Tz (base frame)
        :param q_null: the joint rest position of the null-space spring, rad
        """
        qa = np.array(q, dtype=float)
        m = np.array(mass, dtype=float).reshape(N_JOINTS, N_JOINTS)
        jac = wrench_jacobian(jacobian_wire)
        kc = np.maximum(np.array(stiffness, dtype=float), 0.0)
        dc = 2.0 * np.array(damping, dtype=float) * np.sqrt(kc * _CART_MASS)
        xd = np.array(x_d, dtype=float)
        xa = np.array(pose, dtype=float)
        error = np.concatenate((xd[[3, 7, 11]] - xa[[3, 7, 11]], rotation_error(x_d, pose)))
        force = kc * error + np.array(wrench, dtype=float)
        spring = NULL_SPACE_STIFFNESS_NM_PER_RAD * (np.array(q_null) - qa)
        null = spring - jac.T @ _wrench_of(jac, spring)
        tau = jac.T @ force + null
        k_q = jac.T @ (kc[:, None] * jac)
        d_q = jac.T @ (dc[:, None] * jac) + np.diag(_FRICTION)
        self.motor = tuple((tau - d_q @ self.v).tolist())
        return self._advance(qa, m, k_q, d_q, tau + np.array(tau_ext), dt)

    def _advance(self, q: np.ndarray, m: np.ndarray, k_q: np.ndarray, d_q: np.ndarray,
                 tau: np.ndarray, dt: float) -> tuple[float, ...]:
        v = np.linalg.solve(m + dt * d_q + dt * dt * k_q, m @ self.v + dt * tau)
        q_new = q + dt * v
        stopped = (q_new < self._lower) | (q_new > self._upper)
        v[stopped] = 0.0
        self.v = v
        return tuple(np.clip(q_new, self._lower, self._upper).tolist())


def external_joint_torque(tau_push: Sequence[float], wrench: Sequence[float],
                          jacobian_wire: Sequence[float]) -> tuple[float, ...]:
    """Return the joint torque of joint pushes plus a flange wrench (base frame), Nm."""
    if not any(wrench):
        return tuple(float(t) for t in tau_push)
    jac = wrench_jacobian(jacobian_wire)
    return tuple((np.array(tau_push, dtype=float) + jac.T @ np.array(wrench)).tolist())


def external_wrench(tau_push: Sequence[float], wrench: Sequence[float],
                    jacobian_wire: Sequence[float]) -> tuple[float, ...]:
    """
    Return the flange wrench the external load amounts to (Fx Fy Fz Tx Ty Tz, base frame).

    Joint pushes count through the pseudo-inverse of ``J^T`` (the part a wrench can explain).
    """
    if not any(tau_push):
        return tuple(float(w) for w in wrench)
    jac = wrench_jacobian(jacobian_wire)
    explained = _wrench_of(jac, np.array(tau_push, dtype=float))
    return tuple((np.array(wrench, dtype=float) + explained).tolist())


def _wrench_of(jac: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Return ``pinv(J^T) tau`` = ``(J J^T)^-1 J tau`` (damped by 1e-9 near singularities)."""
    return np.linalg.solve(jac @ jac.T + 1e-9 * np.eye(6), jac @ tau)
