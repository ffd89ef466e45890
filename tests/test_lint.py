"""The code passes the lint a ROS Python package is expected to pass (ruff: flake8 + pep257)."""
from __future__ import annotations

from pathlib import Path
import shutil
import subprocess

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]



def test_ruff_clean():
    ruff = shutil.which('ruff')
    if ruff is None:
        pytest.skip('ruff is not installed (tools/bootstrap.sh installs it)')
    result = subprocess.run([ruff, 'check', 'src', 'tests'], cwd=REPO_ROOT,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
