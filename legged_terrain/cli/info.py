"""``legged-terrain info``: versions of the package, rclpy, the RMW and the interfaces."""

import argparse
import json
import os
import sys
from typing import Any

from legged_terrain import __version__


def _ament_package_version(package: str) -> tuple[str, str]:
    """Return (version, prefix) of an ament package from its package.xml, or ('not found', '')."""
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_prefix,
            get_package_share_directory,
        )
    except ImportError:
        return 'not found (ament_index_python missing)', ''
    try:
        share = get_package_share_directory(package)
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        return 'not found', ''
    import re
    try:
        with open(os.path.join(share, 'package.xml'), encoding='utf-8') as stream:
            match = re.search(r'<version>([^<]+)</version>', stream.read())
    except OSError:
        return 'unknown', prefix
    return (match.group(1).strip() if match else 'unknown'), prefix


def _distribution_version(distribution: str) -> str:
    """Return the installed version of a Python distribution, '' when not installed."""
    import importlib.metadata
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return ''


def collect() -> dict[str, str]:
    """Collect the versions and locations that ``info`` prints."""
    info: dict[str, str] = {'legged_terrain': __version__}
    info['python'] = sys.version.split()[0]
    info['ros_distro'] = os.environ.get('ROS_DISTRO', 'jazzy (PyPI wheels)')
    version, _ = _ament_package_version('rclpy')
    try:
        import rclpy  # noqa: F401
        from rclpy.utilities import get_rmw_implementation_identifier
        info['rclpy'] = version
        wheel = _distribution_version('ros-rclpy')
        if wheel:
            info['rclpy'] += f' (wheel ros-rclpy {wheel})'
        info['rmw_implementation'] = get_rmw_implementation_identifier()
    except ImportError as error:
        info['rclpy'] = f'not importable: {error}'
        info['rmw_implementation'] = 'unknown'
    rmw = info['rmw_implementation']
    if rmw not in ('unknown',):
        info['rmw_version'], _ = _ament_package_version(rmw)
    info['legged_terrain_msgs'], prefix = _ament_package_version('legged_terrain_msgs')
    info['legged_terrain_msgs_prefix'] = prefix
    info['legged_terrain_ament'], prefix = _ament_package_version('legged_terrain')
    info['legged_terrain_prefix'] = prefix
    info['ros_domain_id'] = os.environ.get('ROS_DOMAIN_ID', '0 (default)')
    from legged_terrain.description import robots_dir, shipped_names
    info['robots'] = f'{", ".join(shipped_names())} ({robots_dir()}; --robot NAME|PATH.yaml)'
    return info


def _run(args: argparse.Namespace) -> int:
    info = collect()
    if args.format == 'json':
        print(json.dumps(info, indent=2))
    else:
        width = max(len(key) for key in info)
        for key, value in info.items():
            print(f'{key:<{width}}  {value}')
    missing = [k for k in ('rclpy', 'legged_terrain_msgs') if info[k].startswith('not')]
    if missing:
        print(f'error: {", ".join(missing)} not available; did you `source env.sh`?',
              file=sys.stderr)
        return 1
    return 0


def register(subparsers: Any) -> None:
    """Add the ``info`` subcommand."""
    parser = subparsers.add_parser(
        'info', help='print versions of the package, rclpy, the RMW and the interfaces')
    parser.add_argument('--format', choices=('text', 'json'), default='text')
    parser.set_defaults(func=_run)
