# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The ROS 2 side: the ``lwr4_fri_bridge`` node and its clients.

``node`` (the node: topics, services, callbacks), ``parameters`` (its parameter table and
checks), ``diagnostics`` (its status messages from snapshots), ``goal_status`` (the goal
vocabulary the node and its clients share), ``conversions`` (messages <-> core types),
``move_cli`` (``lwr4_move``) and ``demo`` (``lwr4_demo``). ``lwr4_record`` (``recorder``)
writes bags of every cycle from the loop's state ring, with the CDR templates of the
per-cycle topics (``cdr``, ``cycle_topics``). The only folder that may import rclpy and
message packages; everything it drives comes from ``loop`` and below.
"""
