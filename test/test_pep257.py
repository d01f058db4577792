# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""ament_pep257 over the whole package."""

from ament_pep257.main import main
import pytest


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    """Run pep257 with ament's configuration."""
    rc = main(argv=['.', 'test'])
    assert rc == 0, 'Found code style errors / warnings'
