# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""Each test session runs in a ROS domain of its own (see conftest.py)."""

import os
from pathlib import Path
import subprocess
import sys


def test_a_second_session_takes_another_domain_than_this_one():
    """A session started now, asking for our domain, is given a free one instead."""
    ours = os.environ['ROS_DOMAIN_ID']
    here = Path(__file__).resolve().parent
    result = subprocess.run(
        [sys.executable, '-c', 'import os, conftest; print(os.environ["ROS_DOMAIN_ID"])'],
        cwd=here, env=dict(os.environ, ROS_DOMAIN_ID=ours), capture_output=True, text=True,
        timeout=60, check=True)
    theirs = result.stdout.strip()
    assert theirs.isdigit() and theirs != ours, (ours, theirs)
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
