# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The KRC on the other end of the wire: ``lwr4_fri_sim`` (``python -m lwr4_fri_bridge.sim``).

Processes that start it name the module through :data:`lwr4_fri_bridge.SIM_MODULE`.

It runs the KRL handshake, grades the link, models the arm and injects faults. May import the
ground floor, ``fri`` and ``kinematics``; nothing above (no motion, loop or ROS).
"""
