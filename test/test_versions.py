"""One version everywhere: package.xml, setup.py, the interfaces and __version__."""

from pathlib import Path
import re
import subprocess
import sys

import legged_terrain

ROOT = Path(__file__).resolve().parents[1]


def _xml_version(path: Path) -> str:
    match = re.search(r'<version>([^<]+)</version>', path.read_text())
    assert match, f'{path} has no <version>'
    return match.group(1).strip()


def test_versions_agree():
    version = _xml_version(ROOT / 'package.xml')
    assert _xml_version(ROOT / 'msg_defs' / 'package.xml') == version
    assert legged_terrain.__version__ == version
    result = subprocess.run([sys.executable, 'setup.py', '--version'], cwd=ROOT,
                            capture_output=True, text=True, check=True)
    assert result.stdout.strip().splitlines()[-1] == version


def test_package_manifest_is_format_3_ament_python():
    text = (ROOT / 'package.xml').read_text()
    assert '<package format="3">' in text
    assert '<build_type>ament_python</build_type>' in text
    assert '<exec_depend>legged_terrain_msgs</exec_depend>' in text
    assert (ROOT / 'resource' / 'legged_terrain').is_file()
