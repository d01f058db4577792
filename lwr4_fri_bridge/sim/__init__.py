# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The KRC on the other end of the wire: ``lwr4_fri_sim`` (``python -m lwr4_fri_bridge.sim``).

Processes that start it name the module through :data:`lwr4_fri_bridge.SIM_MODULE`.

It runs the KRL handshake, grades the link, models the arm (``arm_model``; the impedance
strategies in ``impedance`` and ``impedance_arm``, what it checks in ``command_checks``) and
injects faults and loads (``faults``, ``loads``); ``ahead`` computes a moving cycle when its
answer arrives. May import the
ground floor, ``fri`` and ``kinematics``; nothing above (no motion, loop or ROS).
"""
