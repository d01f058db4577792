# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The core below the ROS node never imports rclpy (checked in a fresh interpreter)."""

import pkgutil
import subprocess
import sys

import lwr4_fri_bridge

ROS_MODULES = {'lwr4_fri_bridge.node', 'lwr4_fri_bridge.conversions', 'lwr4_fri_bridge.move_cli',
               'lwr4_fri_bridge.pendant', 'lwr4_fri_bridge.demo', 'lwr4_fri_bridge.ros_env'}


def _core_modules() -> list[str]:
    names = [m.name for m in pkgutil.walk_packages(lwr4_fri_bridge.__path__, 'lwr4_fri_bridge.')]
    return sorted(n for n in names if n not in ROS_MODULES)


def test_core_modules_do_not_import_rclpy():
    """Import every core module in a subprocess and check rclpy stayed out."""
    modules = _core_modules()
    assert 'lwr4_fri_bridge.fri.protocol' in modules
    code = ('import importlib, sys\n'
            f'for name in {modules!r}:\n'
            '    importlib.import_module(name)\n'
            'bad = sorted(m for m in sys.modules\n'
            "             if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py'))\n"
            'print(bad)\n'
            'sys.exit(1 if bad else 0)\n')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
