#!/usr/bin/env python3
"""Check the layering of the packages: exit 1 and name each import that breaks it.

Every module of ``hade_impedance``, ``frog_terrain`` and ``legged_terrain`` lies in one room of
one layer, and may import only from its own layer and the layers below it:

- 1, ROS floor: ``legged_terrain.ros``, ``legged_terrain.bag`` (rclpy, messages, rosbags, mcap);
- 2, cores: ``hade_impedance``, ``frog_terrain``, ``legged_terrain.gait``, not their ``nodes``
  (numpy, scipy; no ROS, no message, no bag library, and not layer 1);
- 3, nodes: ``*.nodes``, ``legged_terrain.sources`` (layers 1 and 2);
- 4, application: ``legged_terrain.cli``, ``.offline``, ``.report``, ``.graph``,
  ``.description`` (everything).

So a core never imports ROS, a message type or a node; a node never imports the command line;
nothing below imports anything above. Besides, no module imports a private name (one starting
with ``_``) from another top-level package. Nor does any module tune the interpreter
(``sys.setswitchinterval``, ``gc.freeze``, ``gc.disable``) or reach into a private member of an
object that is not its own (``obj._name`` where ``obj`` is not ``self`` or ``cls``). Imports and
attributes are read from the syntax tree, so an import inside a function is caught too.

Usage: ``python scripts/check_purity.py [ROOT]``
"""

import ast
from pathlib import Path
import sys

PACKAGES = ('hade_impedance', 'frog_terrain', 'legged_terrain')
FLOOR, CORE, NODES, APPLICATION = 1, 2, 3, 4
LAYER_NAMES = {FLOOR: 'ROS floor', CORE: 'core', NODES: 'node', APPLICATION: 'application'}
# Rooms by module prefix; the longest matching prefix decides.
ROOMS = {
    'legged_terrain.ros': FLOOR,
    'legged_terrain.bag': FLOOR,
    'hade_impedance': CORE,
    'frog_terrain': CORE,
    'legged_terrain.gait': CORE,
    'hade_impedance.nodes': NODES,
    'frog_terrain.nodes': NODES,
    'legged_terrain.gait.nodes': NODES,
    'legged_terrain.sources': NODES,
    'legged_terrain.cli': APPLICATION,
    'legged_terrain.offline': APPLICATION,
    'legged_terrain.report': APPLICATION,
    'legged_terrain.graph': APPLICATION,
    'legged_terrain.description': APPLICATION,
    'legged_terrain': FLOOR,  # the package itself: its __init__ (version) only
}
ROS_TOPS = ('rclpy', 'launch', 'launch_ros', 'ament_index_python', 'rosbags', 'mcap',
            'mcap_ros2')


def layer_of(module: str) -> int | None:
    """Return the layer of a project module name, or None for another library."""
    best = None
    for prefix in ROOMS:
        if (module == prefix or module.startswith(prefix + '.')) and (
                best is None or len(prefix) > len(best)):
            best = prefix
    return None if best is None else ROOMS[best]


def is_ros_library(name: str) -> bool:
    """Return whether ``name`` is ROS, a message package or a bag library."""
    top = name.split('.')[0]
    return (top in ROS_TOPS or top.startswith('rosidl')
            or top.endswith(('_msgs', '_srvs', '_interfaces')))


def module_name(root: Path, path: Path) -> str:
    """Return the dotted module name of ``path`` under ``root``."""
    parts = list(path.relative_to(root).with_suffix('').parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


def imported(node: ast.AST) -> list[tuple[str, list[str]]]:
    """Return (module, imported names) of an import statement; [] for anything else."""
    if isinstance(node, ast.Import):
        return [(alias.name, []) for alias in node.names]
    if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
        return [(node.module, [alias.name for alias in node.names])]
    return []


def violations(root: Path, path: Path) -> list[str]:
    """Return one message per import of the module at ``path`` that breaks the layering."""
    here = module_name(root, path)
    layer = layer_of(here)
    tree = ast.parse(path.read_text(encoding='utf-8'), filename=str(path))
    found = []
    for node in ast.walk(tree):
        for module, names in imported(node):
            where = f'{path}:{node.lineno}'
            targets = [module] + [f'{module}.{name}' for name in names]
            if layer == CORE and any(is_ros_library(t) for t in targets):
                found.append(f'{where}: core module imports {module!r}')
                continue
            target_layers = [layer_of(t) for t in targets if layer_of(t) is not None]
            top_layer = max(target_layers, default=None)
            # 'from legged_terrain import x' names the package (layer 1) and its module x
            if top_layer is not None and layer is not None and top_layer > layer:
                found.append(f'{where}: {LAYER_NAMES[layer]} module imports {module!r} '
                             f'({LAYER_NAMES[top_layer]} layer)')
                continue
            if layer == CORE and top_layer == FLOOR and module != 'legged_terrain':
                found.append(f'{where}: core module imports {module!r} (ROS floor)')
                continue
            same_package = module.split('.')[0] == here.split('.')[0]
            private = [n for n in names if n.startswith('_') and not n.startswith('__')]
            if private and not same_package:
                found.append(f'{where}: imports private {", ".join(private)} from {module!r}')
    return found


NAMEDTUPLE_API = frozenset({'_replace', '_asdict', '_fields', '_make', '_field_defaults'})
"""collections.namedtuple's public methods, named with a leading underscore by design."""
PUBLIC_UNDERSCORED = frozenset({('os', '_exit')})
"""Documented public functions of the standard library whose names start with an underscore."""
TUNING = {('sys', 'setswitchinterval'), ('gc', 'freeze'), ('gc', 'disable')}


def private_access(path: Path) -> list[str]:
    """Return one message per interpreter tuning or private member reached from outside."""
    tree = ast.parse(path.read_text(encoding='utf-8'), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Attribute):
            continue
        owner = node.value.id if isinstance(node.value, ast.Name) else None
        if (owner, node.attr) in TUNING:
            found.append(f'{path}:{node.lineno}: tunes the interpreter ({owner}.{node.attr})')
        elif (node.attr.startswith('_') and not node.attr.startswith('__')
              and owner not in ('self', 'cls') and node.attr not in NAMEDTUPLE_API
              and (owner, node.attr) not in PUBLIC_UNDERSCORED):
            found.append(f'{path}:{node.lineno}: reaches a private member (.{node.attr})')
    return found


def project_modules(root: Path) -> list[Path]:
    """List the modules of the three packages under ``root``."""
    return [path for package in PACKAGES for path in sorted((root / package).rglob('*.py'))]


def main(argv: list[str]) -> int:
    """Check the tree at argv[0] (default: the repository); return the exit status."""
    root = Path(argv[0]) if argv else Path(__file__).resolve().parents[1]
    modules = project_modules(root)
    problems = [problem for path in modules
                for problem in violations(root, path) + private_access(path)]
    for problem in problems:
        print(problem, file=sys.stderr)
    if problems:
        print(f'layering check: {len(problems)} import(s) break the layers', file=sys.stderr)
        return 1
    print(f'layering check: {len(modules)} modules keep their layers')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
