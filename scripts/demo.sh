#!/usr/bin/env bash
# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
#
# The main job: the KRC simulator and the ROS 2 bridge node as processes; PTP to the thesis's
# first test pose and LIN to its second through the node's services; a target/reached table.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/venv.sh"
cd "$ROOT"
exec python -m lwr4_fri_bridge.ros.demo "$@"
