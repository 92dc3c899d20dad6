"""The layering check finds imports that break the layers, and the tree has none."""

from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / 'scripts' / 'check_purity.py'


def _run(root: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), str(root)], capture_output=True,
                          text=True, check=False)


def _write(root: Path, relative: str, text: str) -> None:
    path = root / relative
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def test_repository_keeps_its_layers():
    result = _run(ROOT)
    assert result.returncode == 0, result.stderr


def test_check_names_each_violation(tmp_path):
    _write(tmp_path, 'hade_impedance/ok.py', 'import numpy\nfrom frog_terrain import knn\n')
    _write(tmp_path, 'hade_impedance/bad.py', 'def f():\n    import rclpy\n')
    _write(tmp_path, 'hade_impedance/msgs.py', 'from geometry_msgs.msg import WrenchStamped\n')
    _write(tmp_path, 'hade_impedance/bags.py', 'import rosbags\n')
    _write(tmp_path, 'hade_impedance/floor.py', 'from legged_terrain.ros import qos\n')
    _write(tmp_path, 'hade_impedance/nodes/node.py',
           'import rclpy\nfrom legged_terrain.ros import qos\n')  # nodes stand on the floor
    _write(tmp_path, 'frog_terrain/nodes/up.py', 'from legged_terrain.cli import main\n')
    _write(tmp_path, 'legged_terrain/ros/down.py', 'from hade_impedance import rls\n')
    _write(tmp_path, 'legged_terrain/bag/pkg.py', 'from legged_terrain import graph\n')
    _write(tmp_path, 'legged_terrain/cli/app.py',
           'import rclpy\nfrom hade_impedance.nodes import node\n')  # the top sees all
    _write(tmp_path, 'legged_terrain/offline/private.py', 'from hade_impedance.rls import _x\n')
    _write(tmp_path, 'legged_terrain/offline/tuning.py',
           'import gc, sys\ngc.freeze()\nsys.setswitchinterval(1e-4)\n')
    _write(tmp_path, 'legged_terrain/offline/reach.py',
           'def f(reader):\n    return reader._storages, reader._replace, reader.__class__\n')
    result = _run(tmp_path)
    assert result.returncode == 1
    err = result.stderr
    assert 'bad.py:2' in err and "'geometry_msgs.msg'" in err and "'rosbags'" in err
    assert "floor.py:1: core module imports 'legged_terrain.ros'" in err
    assert "up.py:1: node module imports 'legged_terrain.cli'" in err
    assert "down.py:1: ROS floor module imports 'hade_impedance'" in err
    assert "pkg.py:1: ROS floor module imports 'legged_terrain'" in err
    assert "private.py:1: imports private _x from 'hade_impedance.rls'" in err
    assert 'tuning.py:2: tunes the interpreter (gc.freeze)' in err
    assert 'tuning.py:3: tunes the interpreter (sys.setswitchinterval)' in err
    assert 'reach.py:2: reaches a private member (._storages)' in err
    assert '_replace' not in err and '__class__' not in err
    for clean in ('ok.py', 'node.py', 'app.py'):
        assert clean not in err
    assert err.count('\n') == 12   # eleven violations and the summary line
