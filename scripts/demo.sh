#!/usr/bin/env bash
# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
#
# The main job: start the KRC simulator and drive it with the remote, printing what happens.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/venv.sh"
cd "$ROOT"
exec python -m lwr4_fri_bridge.fri.remote_demo "$@"
