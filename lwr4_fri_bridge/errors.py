# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Exception types of lwr4_fri_bridge.

The tree::

    BridgeError
     +-- ProtocolError          a datagram that is not a valid FRI 1.0 packet (``reason``)
     +-- EndpointError          a socket operation failed (wraps the OSError)
     |    +-- EndpointTimeout   nothing arrived in time (also a TimeoutError)
     +-- KinematicsError
     |    +-- UnreachableError  the pose is out of the arm's reach (``distance_m``)
     |    +-- JointLimitError   every solution breaks a joint limit (``joint``, ``excess_rad``)
     +-- MotionError            a motion cannot be planned or was aborted (``reason``)
     +-- LimitViolation         a command broke a limit the guard enforces
     +-- ConfigError            a configuration value is invalid
     +-- StateRingError         a shared-memory state ring cannot be created or attached

Bad arguments (wrong length, NaN) raise ``ValueError``.
"""

from __future__ import annotations


class BridgeError(Exception):
    """Base class of every error raised by lwr4_fri_bridge."""


class ProtocolError(BridgeError):
    """A datagram is not a valid FRI 1.0 packet; ``reason`` says why."""

    def __init__(self, reason: object, message: str) -> None:
        """Keep the machine-readable ``reason`` next to the message."""
        super().__init__(message)
        self.reason = reason


class EndpointError(BridgeError):
    """A UDP socket operation failed."""


class EndpointTimeout(EndpointError, TimeoutError):
    """No datagram arrived within the timeout."""


class KinematicsError(BridgeError):
    """A kinematics problem has no acceptable solution."""


class UnreachableError(KinematicsError):
    """The pose lies outside the arm's reach; ``distance_m`` is how far out."""

    def __init__(self, message: str, distance_m: float = 0.0) -> None:
        """Keep how far out of reach the pose is, in metres."""
        super().__init__(message)
        self.distance_m = distance_m


class JointLimitError(KinematicsError):
    """Every solution breaks a joint limit; ``joint`` and ``excess_rad`` say which and how far."""

    def __init__(self, message: str, joint: int = -1, excess_rad: float = 0.0) -> None:
        """Keep the offending joint index (FRI order) and the excess in radians."""
        super().__init__(message)
        self.joint = joint
        self.excess_rad = excess_rad


class MotionError(BridgeError):
    """A motion cannot be planned, was refused or was aborted."""


class LimitViolation(BridgeError):
    """A command broke a limit that the command guard enforces."""


class ConfigError(BridgeError):
    """A configuration value is invalid."""


class StateRingError(BridgeError):
    """A shared-memory state ring cannot be created, attached or written."""
