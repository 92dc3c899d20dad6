"""ament_python package legged_terrain.

Every module of a node folder (``NODE_FOLDERS``) that defines ``main()`` becomes the executable
``<name>``, installed where ``ros2 run legged_terrain <name>`` looks it up
(``<prefix>/lib/legged_terrain/<name>``).  The command line ``legged-terrain`` is installed there
too, and into ``<prefix>/bin`` so that a sourced workspace has it on PATH.
"""

from glob import glob
import importlib.util
import os
import re
import sys

from setuptools import find_packages, setup
from setuptools.command.develop import develop
from setuptools.command.install_scripts import install_scripts

PACKAGE = 'legged_terrain'
HERE = os.path.dirname(os.path.abspath(__file__))


def _version() -> str:
    """Read the version from package.xml, the single source of truth."""
    with open(os.path.join(HERE, 'package.xml'), encoding='utf-8') as stream:
        match = re.search(r'<version>([^<]+)</version>', stream.read())
    if match is None:
        raise RuntimeError('package.xml has no <version> element')
    return match.group(1).strip()


NODE_FOLDERS = ('hade_impedance/nodes', 'frog_terrain/nodes', 'legged_terrain/gait/nodes',
                'legged_terrain/sources')
"""The folders of node modules: each one there with a top-level ``main(args=None)`` (the node
main() shape; a ``python -m`` helper such as the telemetry emulator takes ``argv``) is an
executable."""
APPLICATION_EXECUTABLES = ['terrain_graph = legged_terrain.cli.terrain_graph:main',
                           'legged-terrain = legged_terrain.cli.main:main']


def _node_entry_points() -> list[str]:
    """List one console script per node module that defines main()."""
    entries = []
    for folder in NODE_FOLDERS:
        for path in sorted(glob(os.path.join(HERE, folder, '*.py'))):
            name = os.path.splitext(os.path.basename(path))[0]
            if name.startswith('_'):
                continue
            with open(path, encoding='utf-8') as stream:
                if re.search(r'^def main\(args=None\)', stream.read(), re.MULTILINE) is None:
                    continue
            entries.append(f'{name} = {folder.replace("/", ".")}.{name}:main')
    return entries


def _launcher_scripts(entry_points: list[str]) -> list[tuple[str, str]]:
    """Return (name, text) of the executable of each console script: a launcher script.

    setuptools' own wrapper imports importlib.metadata (a tenth of a second on a loaded
    machine) before anything of ours runs, so a Ctrl-C then prints a traceback; this one imports
    only ``legged_terrain.cli.launcher`` (see there) and the target under its handlers.
    """
    spec = importlib.util.spec_from_file_location(
        'legged_terrain_launcher', os.path.join(HERE, 'legged_terrain', 'cli', 'launcher.py'))
    launcher = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(launcher)
    block = launcher.env_blocks_signals()
    scripts = []
    for entry in entry_points:
        name, target = (part.strip() for part in entry.split('='))
        scripts.append((name, launcher.script(sys.executable, name, target, block)))
    return scripts


class Develop(develop):
    """``setup.py develop`` (colcon --symlink-install) writing the launcher scripts."""

    def install_wrapper_scripts(self, dist):
        if self.exclude_scripts:
            return
        for name, text in _launcher_scripts(CONSOLE_SCRIPTS):
            self.write_script(name, text)


class InstallScripts(install_scripts):
    """``setup.py install`` (colcon without --symlink-install) writing the launcher scripts."""

    def run(self):
        super().run()
        if self.no_ep:
            return
        for name, text in _launcher_scripts(CONSOLE_SCRIPTS):
            self.write_script(name, text)


CONSOLE_SCRIPTS = APPLICATION_EXECUTABLES + _node_entry_points()

setup(
    name=PACKAGE,
    version=_version(),
    packages=find_packages(include=['hade_impedance*', 'frog_terrain*', 'legged_terrain*']),
    package_data={'hade_impedance': ['py.typed'], 'frog_terrain': ['py.typed', 'data/*'],
                  'legged_terrain': ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/robots', glob('robots/*.yaml')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.py')),
        ('bin', ['scripts/legged-terrain']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='legged_terrain maintainers',
    maintainer_email='maintainers@legged-terrain.invalid',
    description='Terrain sensing for legged robots as a graph of rclpy nodes.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': CONSOLE_SCRIPTS,
    },
    cmdclass={'develop': Develop, 'install_scripts': InstallScripts},
)
