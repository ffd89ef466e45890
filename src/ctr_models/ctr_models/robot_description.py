"""The joint part of a robot description (``config/robot/*.yaml``): one parse for every reader.

A robot description names the robot and its joints in drive order. This module reads what
every package needs of each joint: its ``name``, ``kind`` (``rotation``, rad; or
``translation``, m), ``position_limits`` ``[min, max]``, ``velocity_max`` and
``acceleration_max``. The CAN driver and the simulated amplifiers
(``ctr_hw_can.description``) build on it and read the rest of each joint, the drive part
(encoder counts, gear ratio, lead screw, offset, following-error window), from
:attr:`RobotJoint.drive`; teleop checks its model and velocity limits against it and
``ctr_models.joints`` derives the seed-002 joint map's operating limits from it.

Keys this module does not read are kept in :attr:`RobotJoint.drive` unchecked: their
reader checks them (``ctr_hw_can.description`` refuses an unknown key, so a stack with the
driver never runs on a misspelt one).

Bad input raises :class:`DescriptionError` naming the file and the field. Paths are taken
as given: a relative one is resolved against the config directory by the caller
(``ctr_common.paths``), which this package, the numerical core, does not import. Neither
rclpy nor numpy is imported here: ``ctr_hw_can`` reads descriptions without numpy.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
import math
from pathlib import Path
from types import MappingProxyType
from typing import Any

from ctr_models.errors import CtrInputError
from ctr_models.yaml_util import safe_load

__all__ = ['DescriptionError', 'JOINT_KINDS', 'JOINT_KEYS', 'RobotJoint', 'RobotJoints',
           'finite_number', 'load_robot_joints', 'parse_robot_joints', 'read_description']

JOINT_KINDS = ('rotation', 'translation')
# The keys of a joint that this module reads (all required).
JOINT_KEYS = frozenset({'name', 'kind', 'position_limits', 'velocity_max',
                        'acceleration_max'})


class DescriptionError(CtrInputError):
    """An invalid robot or bus description; the message names the file and the field."""

    def __init__(self, path: Path | str, field: str, reason: str):
        super().__init__(f'{path}: {field}: {reason}')
        self.path = str(path)
        self.field = field
        self.reason = reason


@dataclass(frozen=True)
class RobotJoint:
    """One joint of a robot description: what every reader needs (SI units: rad, m)."""

    name: str
    kind: str
    position_min: float
    position_max: float
    velocity_max: float
    acceleration_max: float
    # the joint's other keys (the drive part), as written; checked by their reader
    drive: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}),
                                     compare=False, repr=False)


@dataclass(frozen=True)
class RobotJoints:
    """A robot's name and its joints in drive order."""

    name: str
    joints: tuple[RobotJoint, ...]
    path: str = ''

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names in drive order."""
        return tuple(j.name for j in self.joints)

    def joint(self, name: str) -> RobotJoint:
        """Return joint ``name``; :class:`DescriptionError` naming the joints if none."""
        for joint in self.joints:
            if joint.name == name:
                return joint
        raise DescriptionError(self.path, 'robot.joints', f'no joint {name!r} (joints: '
                               f'{list(self.joint_names)})')


def read_description(path: Path | str, top: str) -> Mapping:
    """Return the mapping ``top`` of the YAML file ``path``; :class:`DescriptionError` if not."""
    path = Path(path)
    try:
        data = safe_load(path.read_text())
    except OSError as error:
        raise DescriptionError(path, top, f'cannot read the file: {error}') from None
    except Exception as error:                  # yaml's errors
        raise DescriptionError(path, top, f'invalid YAML: {error}') from None
    if not isinstance(data, Mapping) or not isinstance(data.get(top), Mapping):
        raise DescriptionError(path, top, f'the file needs a mapping {top!r} at the top')
    return data[top]


def finite_number(path: Path | str, field: str, value: Any, positive: bool = False,
                  allow_zero: bool = True) -> float:
    """Return ``value`` as a float, or raise :class:`DescriptionError` naming ``field``.

    ``positive``: must not be negative (nor zero unless ``allow_zero``).
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
            value):
        raise DescriptionError(path, field, f'must be a finite number, got {value!r}')
    if positive and (value < 0 or (value == 0 and not allow_zero)):
        raise DescriptionError(path, field, f'must be > 0, got {value!r}')
    return float(value)


def _joint(path: Path, where: str, joint: Any) -> RobotJoint:
    if not isinstance(joint, Mapping):
        raise DescriptionError(path, where, f'must be a mapping, got {joint!r}')
    missing = sorted(JOINT_KEYS - set(joint))
    if missing:
        raise DescriptionError(path, f'{where}.{missing[0]}', 'missing')
    name = joint['name']
    if not isinstance(name, str) or not name:
        raise DescriptionError(path, f'{where}.name', f'must be a name, got {name!r}')
    if joint['kind'] not in JOINT_KINDS:
        raise DescriptionError(path, f'{where}.kind', f'must be one of {JOINT_KINDS}, '
                               f'got {joint["kind"]!r}')
    limits = joint['position_limits']
    if not isinstance(limits, Sequence) or isinstance(limits, str) or len(limits) != 2:
        raise DescriptionError(path, f'{where}.position_limits', f'must be [min, max], got '
                               f'{limits!r}')
    low = finite_number(path, f'{where}.position_limits[0]', limits[0])
    high = finite_number(path, f'{where}.position_limits[1]', limits[1])
    if not low < high:
        raise DescriptionError(path, f'{where}.position_limits', f'min {low} must be below '
                               f'max {high}')
    rates = {k: finite_number(path, f'{where}.{k}', joint[k], positive=True, allow_zero=False)
             for k in ('velocity_max', 'acceleration_max')}
    drive = MappingProxyType({k: v for k, v in joint.items() if k not in JOINT_KEYS})
    return RobotJoint(name=name, kind=joint['kind'], position_min=low, position_max=high,
                      drive=drive, **rates)


def parse_robot_joints(path: Path | str, robot: Mapping) -> RobotJoints:
    """Check the joint part of the mapping ``robot`` (the file's top-level ``robot``)."""
    path = Path(path)
    joints = robot.get('joints')
    if not isinstance(joints, Sequence) or isinstance(joints, str) or not joints:
        raise DescriptionError(path, 'robot.joints', 'needs a list of at least one joint')
    result = tuple(_joint(path, f'robot.joints[{i}]', joint) for i, joint in enumerate(joints))
    names = [j.name for j in result]
    if len(set(names)) != len(names):
        raise DescriptionError(path, 'robot.joints', f'duplicate joint names in {names}')
    name = robot.get('name', path.stem)
    if not isinstance(name, str) or not name:
        raise DescriptionError(path, 'robot.name', f'must be a name, got {name!r}')
    return RobotJoints(name, result, str(path))


def load_robot_joints(path: Path | str) -> RobotJoints:
    """Read and check the joint part of a robot description (``config/robot/seed002.yaml``)."""
    return parse_robot_joints(path, read_description(path, 'robot'))
