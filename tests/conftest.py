"""Fixtures shared by the cross-package tests."""
from __future__ import annotations

import os
from pathlib import Path
import shutil

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def _ros_available() -> str | None:
    try:
        import rclpy  # noqa: F401

        import ctr_interfaces.msg  # noqa: F401
    except ImportError as exc:
        return f'rclpy / ctr_interfaces not importable ({exc}); source env.sh after bootstrap'
    return None


ROS_SKIP_REASON = _ros_available()


@pytest.fixture
def node_env():
    """Environment for node subprocesses (the current one: env.sh sourced)."""
    if ROS_SKIP_REASON:
        pytest.skip(ROS_SKIP_REASON)
    if shutil.which('haptic_sim') is None:
        pytest.skip('node executables not on PATH; source env.sh after bootstrap')
    return dict(os.environ)
