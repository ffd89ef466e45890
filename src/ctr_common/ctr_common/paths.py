"""Resolve file parameters (tube sets, case files, models) against the config directory."""
from __future__ import annotations

import os
from pathlib import Path

# The source tree's config/ (src/ctr_common/ctr_common/paths.py -> repository root): what a
# --symlink-install build resolves to when CTR_CONFIG_DIR is not set.
SOURCE_CONFIG_DIR = Path(__file__).resolve().parents[3] / 'config'


def config_dir() -> Path:
    """Return the config directory, the one lookup every package uses.

    ``$CTR_CONFIG_DIR`` (env.sh exports the repository's config/) if set, else the source
    tree's config/ if it exists (a symlink install), else ``./config``.
    """
    base = os.environ.get('CTR_CONFIG_DIR')
    if base:
        return Path(base)
    return SOURCE_CONFIG_DIR if SOURCE_CONFIG_DIR.is_dir() else Path('config')


def resolve_config_path(value: str) -> Path:
    """Return ``value`` as a path: absolute as given, relative to :func:`config_dir` otherwise.

    A path relative to the current directory that exists is taken as it is, so that
    ``--ros-args -p tubeset_file:=./my_tubes.yaml`` works from anywhere.
    """
    path = Path(os.path.expanduser(value))
    if path.is_absolute() or path.exists():
        return path
    return config_dir() / path
