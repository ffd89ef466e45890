"""Reading the stack's ROS messages into numbers, with the reason when that is not possible.

No rclpy import: the functions take any object with the message's fields.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def stamp_seconds(stamp) -> float:
    """Return a builtin_interfaces/Time in seconds."""
    return stamp.sec + 1e-9 * stamp.nanosec


def joint_positions(msg, names: Sequence[str]) -> np.ndarray | str:
    """Return the positions of ``names`` (in order) in a sensor_msgs/JointState, or why not.

    The message may list the joints in any order and carry others; it is refused when it
    lacks one of ``names``, when its name and position arrays differ in length, or when a
    position is not finite.
    """
    if len(msg.position) != len(msg.name):
        return (f'joint state with {len(msg.name)} names but {len(msg.position)} '
                'positions')
    index = {name: i for i, name in enumerate(msg.name)}
    missing = [n for n in names if n not in index]
    if missing:
        return f'joint state without {missing}'
    joints = np.array([msg.position[index[n]] for n in names], dtype=float)
    if not np.all(np.isfinite(joints)):
        return 'joint state with non-finite positions'
    return joints
