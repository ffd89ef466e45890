"""The bootstrap stops with a message naming the missing build tool."""
from __future__ import annotations

import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


BOOTSTRAP = REPO_ROOT / 'tools' / 'bootstrap.sh'


def _fake_path(tmp_path: Path, tools: list[str]) -> str:
    """A PATH holding only the named tools (links to the real ones)."""
    bindir = tmp_path / 'bin'
    bindir.mkdir()
    for tool in tools:
        real = shutil.which(tool)
        if real is None:
            pytest.skip(f'{tool} is not installed here')
        os.symlink(real, bindir / tool)
    os.symlink(sys.executable if sys.version_info[:2] == (3, 11) else shutil.which('python3.11'),
               bindir / 'python3.11')
    return str(bindir)


def _bootstrap(path: str):
    env = {'PATH': path, 'HOME': os.environ.get('HOME', '/tmp')}
    return subprocess.run(['/bin/bash', str(BOOTSTRAP)], env=env, capture_output=True,
                          text=True, timeout=60)


def test_bootstrap_without_cmake_names_cmake(tmp_path):
    result = _bootstrap(_fake_path(tmp_path, ['dirname', 'gcc', 'g++']))
    assert result.returncode != 0
    assert 'cmake is missing' in result.stderr


def test_bootstrap_without_c_compiler_names_it(tmp_path):
    result = _bootstrap(_fake_path(tmp_path, ['dirname', 'cmake', 'g++']))
    assert result.returncode != 0
    assert 'no C compiler' in result.stderr


def test_bootstrap_without_cxx_compiler_names_it(tmp_path):
    result = _bootstrap(_fake_path(tmp_path, ['dirname', 'cmake', 'gcc']))
    assert result.returncode != 0
    assert 'no C++ compiler' in result.stderr


def test_second_bootstrap_is_fast_and_skips_work():
    """With nothing changed the bootstrap skips pip and colcon (it prints so)."""
    result = subprocess.run(['/bin/bash', str(BOOTSTRAP)], capture_output=True, text=True,
                            timeout=600)
    assert result.returncode == 0, result.stderr
    again = subprocess.run(['/bin/bash', str(BOOTSTRAP)], capture_output=True, text=True,
                           timeout=60)
    assert again.returncode == 0, again.stderr
    assert 'requirements unchanged' in again.stdout
    assert 'colcon build skipped' in again.stdout
