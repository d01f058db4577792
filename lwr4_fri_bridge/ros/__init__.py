# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The ROS 2 side: the ``lwr4_fri_bridge`` node, message conversions, ``lwr4_move`` and the demo.

The only folder that may import rclpy and message packages; everything it drives comes from
``loop`` and below.
"""
