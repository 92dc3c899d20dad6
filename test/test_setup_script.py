"""scripts/setup.sh refuses what cannot work with a message naming the step, and leaves a state
that the next run repairs."""

import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture()
def checkout(tmp_path: Path) -> Path:
    """A minimal copy of the project: the set-up script and the pins."""
    (tmp_path / 'scripts').mkdir()
    shutil.copy2(ROOT / 'scripts' / 'setup.sh', tmp_path / 'scripts' / 'setup.sh')
    shutil.copy2(ROOT / 'requirements.txt', tmp_path / 'requirements.txt')
    shutil.copy2(ROOT / 'constraints.txt', tmp_path / 'constraints.txt')
    return tmp_path


def _setup(checkout: Path, **env: str) -> subprocess.CompletedProcess:
    environment = {key: value for key, value in os.environ.items()
                   if key not in ('ROS_DISTRO', 'PYTHON', 'VIRTUAL_ENV')}
    environment.update(env)
    return subprocess.run(['bash', str(checkout / 'scripts' / 'setup.sh')], env=environment,
                          capture_output=True, text=True, timeout=300, check=False)


def test_missing_interpreter_is_named(checkout):
    result = _setup(checkout, PYTHON='/nonexistent/python3.11')
    assert result.returncode != 0
    assert 'FAILED in step "check python"' in result.stderr
    assert '/nonexistent/python3.11' in result.stderr
    assert not (checkout / '.venv').exists()


def test_wrong_python_version_is_refused(checkout, tmp_path_factory):
    fake = tmp_path_factory.mktemp('bin') / 'python3.9'
    fake.write_text('#!/bin/sh\necho 3.9\n')
    fake.chmod(0o755)
    result = _setup(checkout, PYTHON=str(fake))
    assert result.returncode != 0
    assert 'need CPython 3.11' in result.stderr
    assert 'Python 3.9' in result.stderr
    assert not (checkout / '.venv').exists()


def test_other_ros_distro_is_refused(checkout):
    result = _setup(checkout, ROS_DISTRO='humble')
    assert result.returncode != 0
    assert 'ROS_DISTRO=humble' in result.stderr
    assert not (checkout / '.venv').exists()


def test_unreachable_registry_fails_the_install_step_and_leaves_no_stamp(checkout):
    """With no registry, pip fails; no stamp is left, so the next run retries the install."""
    result = _setup(checkout, PYTHON=sys.executable if sys.version_info[:2] == (3, 11)
                    else 'python3.11', PIP_CONFIG_FILE=os.devnull, PIP_NO_INDEX='1',
                    PIP_FIND_LINKS='', PIP_CONSTRAINT='')
    assert result.returncode != 0
    assert 'FAILED in step "install pinned dependencies"' in result.stderr
    assert 'package registry' in result.stderr
    venv = checkout / '.venv'
    assert (venv / '.created').exists()  # the venv itself is complete and reused next time
    assert not list(venv.glob('.requirements-*'))
    assert not (venv / '.ready').exists()
