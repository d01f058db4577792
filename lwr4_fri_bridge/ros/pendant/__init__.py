# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
``lwr4_pendant``: a teach pendant in the terminal, a pure ROS client of the bridge node.

``client`` (the ROS side: topics, services, parameters; no UI), ``jog_hold`` (continuous
jog from key auto-repeat; no ROS, no UI), ``keys`` (the key map), ``view`` (pure text of
the live view), ``goals`` (goal entry parsing and step targets), ``waypoints`` (record,
replay, YAML), ``arm_view`` (top and side view from the joint frames), ``app`` (the
textual App) and ``cli`` (``main``).
"""
