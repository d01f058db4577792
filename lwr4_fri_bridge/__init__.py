# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
ROS 2 driver for the KUKA LWR4+ over the Fast Research Interface 1.0.

Layers, each importing only the ones before it (nothing below ``node`` imports rclpy):
``types``/``errors`` -> ``fri.protocol`` -> ``fri.endpoint`` -> ``kinematics`` ->
``motion`` -> ``control_loop`` -> ``node`` and the command-line clients.
"""

__version__ = '0.1.0'
