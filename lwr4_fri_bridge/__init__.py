# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
ROS 2 driver for the KUKA LWR4+ over the Fast Research Interface 1.0.

One folder per concern, each importing only the ones before it:
``errors``/``robot_types``/``realtime`` (ground floor) -> ``fri`` (wire, endpoint) and
``kinematics`` -> ``sim`` (the KRC simulator) and ``motion`` -> ``loop`` (control loop) ->
``ros`` (the node and command-line clients; the only folder that imports rclpy).
"""

__version__ = '0.1.0'

#: ``python -m SIM_MODULE`` runs the KRC simulator (``lwr4_fri_sim``). The one spelling of
#: that module path for every process that starts a simulator (demos, benchmarks, tests);
#: it lives here because ``fri/remote_demo`` may not import ``sim``.
SIM_MODULE = 'lwr4_fri_bridge.sim'
