#!/usr/bin/env bash
# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
#
# The whole test suite: linters, codec, endpoint, simulator, kinematics, motion, node.
# Extra arguments go to pytest (e.g. scripts/test.sh -k protocol).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/venv.sh"
cd "$ROOT"
exec python -m pytest -p no:cacheprovider "$@" test
