"""Resolve file parameters (tube sets, case files, models) against the config directory."""
from __future__ import annotations

import os
from pathlib import Path


def config_dir() -> Path:
    """Return the config directory: $CTR_CONFIG_DIR (set by env.sh), else ./config."""
    return Path(os.environ.get('CTR_CONFIG_DIR', 'config'))


def resolve_config_path(value: str) -> Path:
    """Return ``value`` as a path: absolute as given, relative to :func:`config_dir` otherwise.

    A path relative to the current directory that exists is taken as it is, so that
    ``--ros-args -p tubeset_file:=./my_tubes.yaml`` works from anywhere.
    """
    path = Path(os.path.expanduser(value))
    if path.is_absolute() or path.exists():
        return path
    return config_dir() / path
