"""The robot and its CAN bus as data: loaders of ``config/robot/*.yaml`` and ``config/bus/*.yaml``.

A robot description names the joints in drive order with their kind, position limits,
velocity and acceleration limits and drive scaling; a bus description names, per joint, the
drive's node id, device description (EDS/DCF), expected identity, feedback PDO and velocity
unit. :func:`joints_from_descriptions` joins them into the driver's
:class:`~ctr_hw_can.config.JointConfig` and
:class:`~ctr_hw_can.config.DriveDescription` tuples. Bad input raises
:class:`DescriptionError` naming the file and the field. No rclpy.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
import math
from pathlib import Path
from typing import Any

from ctr_hw_can.config import (
    JOINT_KINDS,
    VELOCITY_UNITS,
    ConfigError,
    DriveDescription,
    JointConfig,
    config_dir,
)
from ctr_models.errors import CtrInputError
from ctr_models.yaml_util import safe_load


class DescriptionError(CtrInputError):
    """An invalid robot or bus description; the message names the file and the field."""

    def __init__(self, path: Path | str, field: str, reason: str):
        super().__init__(f'{path}: {field}: {reason}')
        self.path = str(path)
        self.field = field
        self.reason = reason


@dataclass(frozen=True)
class JointDescription:
    """One joint of a robot description."""

    name: str
    kind: str
    position_min: float
    position_max: float
    velocity_max: float
    acceleration_max: float
    encoder_counts_per_rev: float
    gear_ratio: float
    lead_screw_pitch_m: float
    position_offset: float = 0.0
    following_error_window: float = 0.0


@dataclass(frozen=True)
class RobotDescription:
    """A robot: its name and joints in drive order."""

    name: str
    joints: tuple[JointDescription, ...]
    path: str = ''

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names in drive order."""
        return tuple(j.name for j in self.joints)


@dataclass(frozen=True)
class BusDrive:
    """One drive of a bus description."""

    joint: str
    node_id: int
    drive: DriveDescription


@dataclass(frozen=True)
class BusDescription:
    """A bus: the master's node id and the drives by joint."""

    master_node_id: int
    drives: tuple[BusDrive, ...]
    path: str = ''

    def for_joint(self, name: str) -> BusDrive | None:
        """Return the drive of joint ``name`` (None when the bus has none)."""
        return next((d for d in self.drives if d.joint == name), None)


def resolve(path: str | Path) -> Path:
    """Return ``path`` resolved against config/ when relative."""
    path = Path(path)
    return path if path.is_absolute() else config_dir() / path


def _read(path: Path, top: str) -> Mapping:
    try:
        data = safe_load(path.read_text())
    except OSError as error:
        raise DescriptionError(path, top, f'cannot read the file: {error}') from None
    except Exception as error:                  # yaml's errors
        raise DescriptionError(path, top, f'invalid YAML: {error}') from None
    if not isinstance(data, Mapping) or not isinstance(data.get(top), Mapping):
        raise DescriptionError(path, top, f'the file needs a mapping {top!r} at the top')
    return data[top]


def _number(path, field, value, positive=False, allow_zero=True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
            value):
        raise DescriptionError(path, field, f'must be a finite number, got {value!r}')
    if positive and (value < 0 or (value == 0 and not allow_zero)):
        raise DescriptionError(path, field, f'must be > 0, got {value!r}')
    return float(value)


_JOINT_KEYS = {'name', 'kind', 'position_limits', 'velocity_max', 'acceleration_max',
               'encoder_counts_per_rev', 'gear_ratio', 'lead_screw_pitch_m',
               'position_offset', 'following_error_window'}


def load_robot_description(path: str | Path) -> RobotDescription:
    """Read and check a robot description (see ``config/robot/seed002.yaml``)."""
    path = resolve(path)
    robot = _read(path, 'robot')
    joints = robot.get('joints')
    if not isinstance(joints, Sequence) or isinstance(joints, str) or not joints:
        raise DescriptionError(path, 'robot.joints', 'needs a list of at least one joint')
    result = []
    for i, joint in enumerate(joints):
        where = f'robot.joints[{i}]'
        if not isinstance(joint, Mapping):
            raise DescriptionError(path, where, f'must be a mapping, got {joint!r}')
        unknown = sorted(set(joint) - _JOINT_KEYS)
        if unknown:
            raise DescriptionError(path, f'{where}.{unknown[0]}', 'unknown key (known: '
                                   f'{sorted(_JOINT_KEYS)})')
        missing = sorted(_JOINT_KEYS - {'position_offset', 'following_error_window'}
                         - set(joint))
        if missing:
            raise DescriptionError(path, f'{where}.{missing[0]}', 'missing')
        name = joint['name']
        if not isinstance(name, str) or not name:
            raise DescriptionError(path, f'{where}.name', f'must be a name, got {name!r}')
        if joint['kind'] not in JOINT_KINDS:
            raise DescriptionError(path, f'{where}.kind', f'must be one of {JOINT_KINDS}, '
                                   f'got {joint["kind"]!r}')
        limits = joint['position_limits']
        if not isinstance(limits, Sequence) or len(limits) != 2:
            raise DescriptionError(path, f'{where}.position_limits', 'must be [min, max]')
        low = _number(path, f'{where}.position_limits[0]', limits[0])
        high = _number(path, f'{where}.position_limits[1]', limits[1])
        if not low < high:
            raise DescriptionError(path, f'{where}.position_limits', f'min {low} must be below '
                                   f'max {high}')
        values = {k: _number(path, f'{where}.{k}', joint[k], positive=True, allow_zero=False)
                  for k in ('velocity_max', 'acceleration_max', 'encoder_counts_per_rev',
                            'gear_ratio')}
        pitch = _number(path, f'{where}.lead_screw_pitch_m', joint['lead_screw_pitch_m'],
                        positive=True)
        if joint['kind'] == 'translation' and pitch <= 0:
            raise DescriptionError(path, f'{where}.lead_screw_pitch_m', 'must be > 0 for a '
                                   'translation')
        result.append(JointDescription(
            name=name, kind=joint['kind'], position_min=low, position_max=high,
            lead_screw_pitch_m=pitch,
            position_offset=_number(path, f'{where}.position_offset',
                                    joint.get('position_offset', 0.0)),
            following_error_window=_number(path, f'{where}.following_error_window',
                                           joint.get('following_error_window', 0.0),
                                           positive=True), **values))
    names = [j.name for j in result]
    if len(set(names)) != len(names):
        raise DescriptionError(path, 'robot.joints', f'duplicate joint names in {names}')
    return RobotDescription(str(robot.get('name', path.stem)), tuple(result), str(path))


_DRIVE_KEYS = {'device', 'vendor_id', 'product_code', 'revision', 'feedback', 'velocity_unit',
               'velocity_exponent', 'configure_velocity_unit', 'rated_torque_mNm'}


def _drive(path: Path, where: str, values: Mapping[str, Any]) -> DriveDescription:
    unknown = sorted(set(values) - _DRIVE_KEYS - {'joint', 'node_id'})
    if unknown:
        raise DescriptionError(path, f'{where}.{unknown[0]}', f'unknown key (known: '
                               f'{sorted(_DRIVE_KEYS | {"joint", "node_id"})})')
    device = values.get('device', '')
    eds = str(resolve(device)) if device else ''
    if eds and not Path(eds).is_file():
        raise DescriptionError(path, f'{where}.device', f'no such file: {eds}')
    unit = values.get('velocity_unit', 'inc/s')
    if unit not in VELOCITY_UNITS:
        raise DescriptionError(path, f'{where}.velocity_unit', f'must be one of '
                               f'{VELOCITY_UNITS}, got {unit!r}')
    drive = DriveDescription(
        eds=eds, vendor_id=values.get('vendor_id'), product_code=values.get('product_code'),
        revision=values.get('revision'),
        feedback=tuple(values.get('feedback', (0x6041, 0x6064, 0x6077))),
        velocity_unit=unit, velocity_exponent=values.get('velocity_exponent', 0),
        configure_velocity_unit=values.get('configure_velocity_unit', True),
        rated_torque_mNm=values.get('rated_torque_mNm'))
    if not isinstance(drive.configure_velocity_unit, bool):
        raise DescriptionError(path, f'{where}.configure_velocity_unit', 'must be true or '
                               f'false, got {drive.configure_velocity_unit!r}')
    try:
        drive.validate(where)
    except ConfigError as error:
        raise DescriptionError(path, error.field, error.reason) from None
    return drive


def load_bus_description(path: str | Path) -> BusDescription:
    """Read and check a bus description (see ``config/bus/seed002.yaml``)."""
    path = resolve(path)
    bus = _read(path, 'bus')
    defaults = bus.get('defaults', {}) or {}
    if not isinstance(defaults, Mapping):
        raise DescriptionError(path, 'bus.defaults', 'must be a mapping')
    master = bus.get('master_node_id', 127)
    if isinstance(master, bool) or not isinstance(master, int) or not 1 <= master <= 127:
        raise DescriptionError(path, 'bus.master_node_id', f'must be in 1..127, got {master!r}')
    entries = bus.get('drives')
    if not isinstance(entries, Sequence) or isinstance(entries, str) or not entries:
        raise DescriptionError(path, 'bus.drives', 'needs a list of at least one drive')
    drives = []
    for i, entry in enumerate(entries):
        where = f'bus.drives[{i}]'
        if not isinstance(entry, Mapping):
            raise DescriptionError(path, where, f'must be a mapping, got {entry!r}')
        node_id = entry.get('node_id')
        if isinstance(node_id, bool) or not isinstance(node_id, int) or not 1 <= node_id <= 127:
            raise DescriptionError(path, f'{where}.node_id', f'must be in 1..127, got '
                                   f'{node_id!r}')
        joint = entry.get('joint')
        if not isinstance(joint, str) or not joint:
            raise DescriptionError(path, f'{where}.joint', f'must name a joint, got {joint!r}')
        drives.append(BusDrive(joint, node_id, _drive(path, where, {**defaults, **entry})))
    ids = [d.node_id for d in drives] + [master]
    if len(set(ids)) != len(ids):
        raise DescriptionError(path, 'bus.drives', f'node ids collide (drives and master): '
                               f'{ids}')
    joints = [d.joint for d in drives]
    if len(set(joints)) != len(joints):
        raise DescriptionError(path, 'bus.drives', f'a joint has two drives: {joints}')
    return BusDescription(master, tuple(drives), str(path))


def joints_from_descriptions(robot: RobotDescription, bus: BusDescription,
                             position_gains: Sequence[float]
                             ) -> tuple[tuple[JointConfig, ...], tuple[DriveDescription, ...]]:
    """Join a robot and its bus into the driver's joints and drive descriptions.

    ``position_gains`` (the driver's, per joint in robot order) complete the joints. Raises
    :class:`DescriptionError` for a joint without a drive or a drive without a joint.
    """
    if len(position_gains) != len(robot.joints):
        raise DescriptionError(robot.path, 'position_gains', f'needs one gain per joint '
                               f'({len(robot.joints)}), got {len(position_gains)}')
    extra = sorted(set(d.joint for d in bus.drives) - set(robot.joint_names))
    if extra:
        raise DescriptionError(bus.path, 'bus.drives', f'drive for unknown joint {extra[0]!r} '
                               f'(robot {robot.name}: {list(robot.joint_names)})')
    joints, drives = [], []
    for joint, gain in zip(robot.joints, position_gains):
        entry = bus.for_joint(joint.name)
        if entry is None:
            raise DescriptionError(bus.path, 'bus.drives', f'no drive for joint {joint.name!r}')
        joints.append(JointConfig(
            name=joint.name, node_id=entry.node_id, kind=joint.kind,
            encoder_counts_per_rev=joint.encoder_counts_per_rev, gear_ratio=joint.gear_ratio,
            lead_screw_pitch_m=joint.lead_screw_pitch_m, position_min=joint.position_min,
            position_max=joint.position_max, velocity_max=joint.velocity_max,
            acceleration_max=joint.acceleration_max, position_gain=float(gain),
            position_offset=joint.position_offset,
            following_error_window=joint.following_error_window))
        drives.append(entry.drive)
    return tuple(joints), tuple(drives)


# The per-joint array parameters that a robot/bus description replaces.
DESCRIBED_ARRAYS = ('joint_names', 'node_ids', 'joint_kinds', 'encoder_counts_per_rev',
                    'gear_ratios', 'lead_screw_pitches_m', 'position_offsets', 'position_min',
                    'position_max', 'velocity_max', 'acceleration_max')


def described_joints(values: Mapping[str, Any], defaults: Mapping[str, Any]
                     ) -> tuple[tuple[JointConfig, ...], tuple[DriveDescription, ...], int]:
    """Return (joints, drives, master node id) from the description parameters.

    Reads ``robot_description`` and ``bus_description``; raises :class:`DescriptionError`
    naming what was wrong.

    A per-joint array parameter set to anything but its default alongside a description is
    refused: the joints must come from one place.
    """
    for key in DESCRIBED_ARRAYS:
        if key in values and key in defaults and list(values[key]) != list(defaults[key]):
            raise DescriptionError(values['robot_description'], key, 'given together with '
                                   'robot_description: the joints come from the description '
                                   f'(remove {key} from the parameter file)')
    if not values.get('bus_description'):
        raise DescriptionError(values['robot_description'], 'bus_description',
                               'robot_description needs a bus_description (node ids, devices)')
    robot = load_robot_description(values['robot_description'])
    bus = load_bus_description(values['bus_description'])
    gains = values.get('position_gains') or [1.0] * len(robot.joints)
    if len(gains) != len(robot.joints):
        raise DescriptionError(robot.path, 'position_gains', f'needs one gain per joint of '
                               f'the description ({len(robot.joints)}), got {len(gains)}')
    joints, drives = joints_from_descriptions(robot, bus, gains)
    windows = values.get('following_error_windows') or []
    if windows and len(windows) == len(joints):
        joints = tuple(replace(j, following_error_window=w) if w > 0 else j
                       for j, w in zip(joints, windows))
    return joints, drives, bus.master_node_id
