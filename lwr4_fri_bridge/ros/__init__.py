# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The ROS 2 side: the ``lwr4_fri_bridge`` node and its clients.

``node`` (the node: topics, services, callbacks), ``parameters`` (its parameter table and
checks), ``diagnostics`` (its status messages from snapshots), ``goal_status`` (the goal
vocabulary the node and its clients share), ``conversions`` (messages <-> core types),
``move_cli`` (``lwr4_move``), ``demo`` (``lwr4_demo``), ``compliance`` (the control-mode and
gain parameters, the additional-load topics), ``teach`` (the teach services) and
``client_messages`` (what the clients build and read: goal poses, parameter values, the
latched status QoS); ``pendant/`` is ``lwr4_pendant``, the teach pendant in the terminal.
``cycle_publisher`` is the node's thread that publishes every cycle from the loop's state
ring, with the CDR templates of the per-cycle topics (``cdr``, ``cycle_topics``);
``lwr4_record`` (``recorder``) and the node's ``~/record`` (``node_recording``) write the
same records into bags. The only folder
that may import rclpy and message packages; everything it drives comes from ``loop`` and
below.
"""
