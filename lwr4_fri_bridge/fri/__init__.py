# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""FRI 1.0 wire protocol, the remote-side UDP endpoint and the KRC simulator (no ROS)."""
