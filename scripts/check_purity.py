#!/usr/bin/env python3
"""Check that the pure cores import no ROS: exit 1 and name each offending import.

A module is pure when it lies in ``hade_impedance/`` or ``frog_terrain/`` outside their
``nodes/`` sub-packages, or is one of the pure modules of ``legged_terrain`` listed in
``PURE_LEGGED_TERRAIN``. A pure module must not import ``rclpy``, ``rosidl*``, any ``*_msgs`` /
``*_srvs`` / ``*_interfaces`` package, nor the ROS rooms of this project (``*.nodes``,
``legged_terrain.conversions``, ``legged_terrain.qos``, ``legged_terrain.diagnostics``,
``legged_terrain.node_main``). Imports are read from the syntax tree, so an import inside a
function is caught too.

Usage: ``python scripts/check_purity.py [ROOT]``
"""

import ast
from pathlib import Path
import sys

PURE_PACKAGES = ('hade_impedance', 'frog_terrain')
PURE_LEGGED_TERRAIN = ('telemetry.py', 'emulator.py', 'cli.py', 'report.py', 'stamps.py',
                       'domain.py')
ROS_ROOMS = ('legged_terrain.conversions', 'legged_terrain.qos', 'legged_terrain.diagnostics',
             'legged_terrain.node_main', 'legged_terrain.nodes', 'hade_impedance.nodes',
             'frog_terrain.nodes')


def is_ros_module(name: str) -> bool:
    """Return whether importing ``name`` brings ROS into a module."""
    top = name.split('.')[0]
    if top in ('rclpy', 'launch', 'launch_ros', 'ament_index_python') or top.startswith('rosidl'):
        return True
    if top.endswith(('_msgs', '_srvs', '_interfaces')):
        return True
    return any(name == room or name.startswith(room + '.') for room in ROS_ROOMS)


def pure_modules(root: Path) -> list[Path]:
    """List the pure modules under ``root``."""
    modules = []
    for package in PURE_PACKAGES:
        for path in sorted((root / package).rglob('*.py')):
            if 'nodes' not in path.relative_to(root / package).parts:
                modules.append(path)
    for name in PURE_LEGGED_TERRAIN:
        path = root / 'legged_terrain' / name
        if path.exists():
            modules.append(path)
    return modules


def violations(path: Path) -> list[str]:
    """Return one message per ROS import in the module at ``path``."""
    tree = ast.parse(path.read_text(encoding='utf-8'), filename=str(path))
    found = []
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f'{node.module}.{alias.name}' for alias in node.names]
        for name in names:
            if is_ros_module(name):
                found.append(f'{path}:{node.lineno}: pure module imports {name!r}')
                break
    return found


def main(argv: list[str]) -> int:
    """Check the tree at argv[0] (default: the repository); return the exit status."""
    root = Path(argv[0]) if argv else Path(__file__).resolve().parents[1]
    modules = pure_modules(root)
    problems = [problem for path in modules for problem in violations(path)]
    for problem in problems:
        print(problem, file=sys.stderr)
    if problems:
        print(f'purity check: {len(problems)} ROS import(s) in pure modules', file=sys.stderr)
        return 1
    print(f'purity check: {len(modules)} pure modules import no ROS')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
