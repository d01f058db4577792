# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The layers import only downwards and only ``ros/`` imports rclpy (checked from the source)."""

import ast
from pathlib import Path
import subprocess
import sys

import lwr4_fri_bridge

PACKAGE_DIR = Path(lwr4_fri_bridge.__file__).resolve().parent
ROS_PREFIX = 'lwr4_fri_bridge.ros'
ROS_ROOTS = ('rclpy', 'rosidl_runtime_py', 'builtin_interfaces', 'geometry_msgs', 'sensor_msgs',
             'std_msgs', 'std_srvs', 'nav_msgs', 'diagnostic_msgs', 'trajectory_msgs',
             'rcl_interfaces')
GROUND = ('errors', 'robot_types', 'realtime')
# Each folder and the folders it may import (the ground floor is always allowed).
ALLOWED = {
    'fri': set(),
    'kinematics': set(),
    'sim': {'fri', 'kinematics'},
    'motion': {'kinematics'},
    'loop': {'fri', 'kinematics', 'motion'},
    'ros': {'fri', 'kinematics', 'motion', 'loop'},
}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE_DIR.parent).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f'{path}: relative import (use absolute imports)'
            found.add(node.module or '')
    return found


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE_DIR.rglob('*.py'))}


def test_every_module_lives_in_a_concern_folder():
    """Apart from the ground floor, every module is inside one of the six folders."""
    for name in _modules():
        parts = name.split('.')
        if len(parts) == 1:
            continue
        assert parts[1] in ALLOWED or parts[1] in GROUND, f'{name} is outside the layout'


def test_imports_go_downwards_and_rclpy_only_in_ros():
    """Each folder imports only the ground floor and the folders below it; ROS only in ros/."""
    for name, path in _modules().items():
        parts = name.split('.')
        folder = parts[1] if len(parts) > 1 and parts[1] in ALLOWED else None
        for imported in _imports(path):
            root = imported.split('.')[0]
            if root in ROS_ROOTS:
                assert name.startswith(ROS_PREFIX), f'{name} imports {imported} outside ros/'
            if root != 'lwr4_fri_bridge' or imported == 'lwr4_fri_bridge':
                continue
            target = imported.split('.')[1]
            if target in GROUND:
                continue
            assert folder is not None, f'ground-floor module {name} imports {imported}'
            assert target == folder or target in ALLOWED[folder], (
                f'{name} imports {imported}: {folder}/ may import only {sorted(ALLOWED[folder])}')


def test_core_modules_do_not_import_rclpy():
    """Import every module outside ros/ in a subprocess and check rclpy stayed out."""
    modules = sorted(n for n in _modules() if not n.startswith(ROS_PREFIX)
                     and not n.endswith('__main__'))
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
