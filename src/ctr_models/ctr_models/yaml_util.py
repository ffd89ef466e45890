"""YAML loading for every file ctr_models reads: YAML 1.2 numbers (no ROS imports).

PyYAML implements YAML 1.1, whose float pattern needs a dot and a signed exponent
(``6.0e+10``): ``60.0e9``, ``65e9`` or ``1.2e-3`` (YAML 1.2 core schema floats, and what
ROS 2's parameter parser, rcl_yaml_param_parser, reads as doubles) come back as
strings. :class:`Yaml12Loader` is a ``SafeLoader`` that also resolves the YAML 1.2 core
schema float forms; everything else is resolved as by ``yaml.safe_load``.
"""
from __future__ import annotations

import re

import yaml

__all__ = ['Yaml12Loader', 'safe_load']


class Yaml12Loader(yaml.SafeLoader):
    """SafeLoader that also reads YAML 1.2 floats (``65e9``, ``60.0e9``, ``1.2e-3``, ``.5``)."""


# YAML 1.2.2 core schema (10.3.2), floats:
#   [-+]? ( \. [0-9]+ | [0-9]+ ( \. [0-9]* )? ) ( [eE] [-+]? [0-9]+ )?
# (only the forms YAML 1.1 misses need adding; plain integers keep resolving to int first).
Yaml12Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'''^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)[eE][-+]?[0-9]+
                   |[-+]?\.[0-9]+
                   |[-+]?[0-9]+\.[0-9]*)$''', re.X),
    list('-+0123456789.'))


def safe_load(text: str):
    """Parse ``text`` like ``yaml.safe_load`` but with YAML 1.2 floats."""
    return yaml.load(text, Loader=Yaml12Loader)  # noqa: S506 (a SafeLoader subclass)
