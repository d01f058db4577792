# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""``python -m lwr4_fri_bridge.sim``: run the KRC simulator (same options as ``lwr4_fri_sim``)."""

import sys

from lwr4_fri_bridge.sim.cli import main

sys.exit(main())
