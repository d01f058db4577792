# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The control loop: the FRI session that answers every measurement, and its API.

The loop runs in a thread or in a process of its own and is driven through
``client.LoopClient`` with goal handles. May import the ground floor, ``fri``,
``kinematics`` and ``motion``; never rclpy.

``messages`` (what crosses the loop's boundary), ``config`` (``LoopConfig``), ``control``
(``ControlLoop``, the session's state machine), ``executor`` (``MotionExecutor``, the
motions in command mode), ``goals`` (``GoalBook``), ``snapshots`` (``SnapshotMaker``, the
bookkeeping after each answer), ``handles`` (``MotionHandle``), ``transport`` (thread and
process transports; a loop process that dies is started again), ``client``
(``LoopClient``), ``process`` (the loop process's entry point), ``ring`` and
``ring_record`` (the shared-memory state ring the loop writes every cycle into and other
processes read), ``modes`` (``ModeManager``: control modes, gains and their switch),
``session_texts`` (what the session says about a measurement) and ``teach`` (teach
waypoints and their replay timing).
"""
