# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""Build the package with colcon as an ament_python package (the ROS-from-apt path)."""

from pathlib import Path
import shutil
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
COPY_IGNORE = shutil.ignore_patterns('.venv', '.git', 'build', 'install', 'log', '__pycache__',
                                     '*.egg-info', '.pytest_cache')


def test_colcon_build_installs_executables_and_data(tmp_path):
    """Build with colcon: executables in lib/<pkg>, the IK kernel, the ament index, data files."""
    src = tmp_path / 'src' / 'lwr4_fri_bridge'
    shutil.copytree(ROOT, src, ignore=COPY_IGNORE)
    colcon = Path(sys.executable).with_name('colcon')
    result = subprocess.run(
        [str(colcon), 'build', '--base-paths', 'src', '--event-handlers', 'console_direct-'],
        cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    install = tmp_path / 'install' / 'lwr4_fri_bridge'
    for exe in ('lwr4_bridge', 'lwr4_move', 'lwr4_demo', 'lwr4_record', 'lwr4_fri_sim'):
        assert (install / 'lib' / 'lwr4_fri_bridge' / exe).is_file(), exe
    kernel = list((install / 'lib').glob(
        'python3*/site-packages/lwr4_fri_bridge/kinematics/_ik_kernel*.so'))
    assert kernel, 'the compiled inverse kinematics kernel (setup.py ext_modules) is missing'
    share = install / 'share'
    assert (share / 'ament_index' / 'resource_index' / 'packages' / 'lwr4_fri_bridge').is_file()
    for path in ('package.xml', 'config/lwr4_fri_bridge.yaml', 'msg_docs/ros_interface.md',
                 'urdf/lwr4.urdf', 'krl/lwr4_fri_bridge.src'):
        assert (share / 'lwr4_fri_bridge' / path).is_file(), path
