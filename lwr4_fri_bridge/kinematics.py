# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Kinematics of the KUKA LWR4+ (numpy and the standard library only, no ROS).

The public facade: import every kinematics name from here. The model, frames and units are
documented in :mod:`lwr4_fri_bridge.chain`.
"""

from .chain import DH_A, DH_ALPHA, DH_D, forward_kinematics, jacobian, joint_frames

__all__ = [
    'DH_A', 'DH_ALPHA', 'DH_D', 'forward_kinematics', 'jacobian', 'joint_frames',
]
