"""The purity check finds ROS imports in pure modules and the tree has none."""

from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / 'scripts' / 'check_purity.py'


def _run(root: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), str(root)], capture_output=True,
                          text=True, check=False)


def test_repository_cores_import_no_ros():
    result = _run(ROOT)
    assert result.returncode == 0, result.stderr


def test_check_names_each_violation(tmp_path):
    core = tmp_path / 'hade_impedance'
    (core / 'nodes').mkdir(parents=True)
    (core / 'ok.py').write_text('import numpy\n')
    (core / 'bad.py').write_text('def f():\n    import rclpy\n')
    (core / 'msgs.py').write_text('from geometry_msgs.msg import WrenchStamped\n')
    (core / 'qos.py').write_text('from legged_terrain.qos import SENSOR\n')
    (core / 'nodes' / 'node.py').write_text('import rclpy\n')  # nodes may import ROS
    result = _run(tmp_path)
    assert result.returncode == 1
    assert 'bad.py:2' in result.stderr
    assert "'geometry_msgs.msg'" in result.stderr
    assert "'legged_terrain.qos'" in result.stderr
    assert 'node.py' not in result.stderr
    assert 'ok.py' not in result.stderr
