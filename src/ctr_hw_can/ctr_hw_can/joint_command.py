"""Map a sensor_msgs/JointState-like command (names, positions, velocities) to drive order."""
from __future__ import annotations

from collections.abc import Sequence

from ctr_models.errors import CtrInputError


class CommandError(CtrInputError):
    """A rejected joint command; ``field`` names what is wrong."""

    def __init__(self, field: str, reason: str):
        super().__init__(f'{field}: {reason}')
        self.field = field
        self.reason = reason


def order_command(names: Sequence[str], positions: Sequence[float],
                  velocities: Sequence[float], joint_names: Sequence[str]
                  ) -> tuple[list[float], list[float] | None]:
    """Return (positions, velocities or None) in ``joint_names`` order.

    ``names`` may list the joints in any order (extra names are ignored); with no names the
    values are taken in drive order. ``velocities`` (feed-forward) may be empty. Raises
    :class:`CommandError` naming the problem (missing joint, mismatched lengths).
    """
    if len(names) == 0:
        if len(positions) != len(joint_names):
            raise CommandError('position', f'{len(positions)} values without names; expected '
                               f'{len(joint_names)} in the order {list(joint_names)}')
        if len(velocities) not in (0, len(joint_names)):
            raise CommandError('velocity', f'expected 0 or {len(joint_names)} values, got '
                               f'{len(velocities)}')
        return list(positions), (list(velocities) if len(velocities) else None)
    if len(positions) != len(names):
        raise CommandError('position', f'{len(positions)} values for {len(names)} names')
    if len(velocities) not in (0, len(names)):
        raise CommandError('velocity', f'{len(velocities)} values for {len(names)} names')
    index = {name: i for i, name in enumerate(names)}
    missing = [name for name in joint_names if name not in index]
    if missing:
        raise CommandError('name', f'command lacks joint(s) {missing}')
    ordered_q = [positions[index[name]] for name in joint_names]
    ordered_v = [velocities[index[name]] for name in joint_names] if len(velocities) else None
    return ordered_q, ordered_v
