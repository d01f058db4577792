# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The FRI 1.0 wire and the PC end of it (standard library only, no ROS, no numpy).

``protocol`` is the one home of the datagram layout (916-byte measurement, 376-byte command);
``handshake`` the KRL handshake constants both ends share; ``strategy`` the control
strategies, their ``cmdFlags`` and impedance command fields; ``endpoint`` the PC-side UDP
endpoint (``sequence``: how it follows the KRC's counter); ``remote_demo`` a minimal
mirroring remote. May import only the ground floor
(``errors``, ``robot_types``, ``realtime``).
"""
