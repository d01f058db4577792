# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""License check (ament_copyright's job): every Python source has the Apache-2.0 header."""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEADER = ('# Copyright ', '# SPDX-License-Identifier: Apache-2.0')
SKIP_DIRS = {'.venv', 'build', 'install', 'log', '.git', '.pytest_cache'}


def _sources() -> list[Path]:
    return sorted(p for p in ROOT.rglob('*.py')
                  if not SKIP_DIRS.intersection(p.relative_to(ROOT).parts))


@pytest.mark.copyright
@pytest.mark.linter
def test_copyright():
    """Each .py file starts with the copyright line and the SPDX identifier."""
    missing = []
    for path in _sources():
        lines = path.read_text(encoding='utf-8').splitlines()[:3]
        if len(lines) < 2 or not lines[0].startswith(HEADER[0]) or lines[1] != HEADER[1]:
            missing.append(str(path.relative_to(ROOT)))
    assert _sources(), 'no sources found'
    assert not missing, 'files without the Apache-2.0 header:\n' + '\n'.join(missing)


@pytest.mark.copyright
@pytest.mark.linter
def test_license_file_and_manifest_agree():
    """The LICENSE file is Apache-2.0 and package.xml says so too."""
    assert 'Apache License' in (ROOT / 'LICENSE').read_text(encoding='utf-8')
    assert '<license>Apache-2.0</license>' in (ROOT / 'package.xml').read_text(encoding='utf-8')
