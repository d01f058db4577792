# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""Test-wide settings: ROS 2 discovery stays on this host, in a private domain."""

import os
import random

# Every ROS process a test starts inherits these (scripts/test.sh sets them as well).
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(1, 100)))
