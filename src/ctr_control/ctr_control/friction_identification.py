"""Identify the rotation drives' friction from their torque actual values (no ROS imports).

A drive's torque actual value (CiA 402 0x6077, ``JointState.effort``) is the tube's torque
plus the friction of its gearbox, bearings and seals; seed 000's estimator needs the tube's
torque alone (eq 14: u_iz(0) = tau_i / k_iz), so each drive's friction has to be known.
It is measured here without a model of the tubes: turning the *whole* tube set about z
(every rotation joint at the same speed) leaves the relative angles, and with them every
elastic torque, unchanged (a free robot's mechanics are invariant under a rigid turn about
its axis), so while the set turns each drive's effort is

    effort_i = h_i + c_i sign(v_i) + b_i v_i + noise,

h_i the (constant) holding torque of its tube, c_i the Coulomb and b_i the viscous friction.
Turning back and forth at several speeds and regressing the efforts on (1, sign v, v), one
least-squares problem per drive, gives c_i and b_i with their standard errors.

- :class:`FrictionPlan` -- the sweeps: for each speed, a turn of ``sweep`` forward and back;
- :func:`fit_friction` -- the regression and its checks (samples in both directions, speeds
  spread enough to separate b from c, friction not negative beyond its uncertainty);
- :func:`save_friction` / :func:`load_friction` -- the file the shape estimator reads
  (``friction_file``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from pathlib import Path

import numpy as np

from ctr_control.result_files import finite_list, read_result_file, write_result_file


@dataclass(frozen=True)
class FrictionPlan:
    """Sweeps of the whole tube set at ``speeds`` (rad/s), ``sweep`` (rad) forward and back."""

    joints: tuple            # start configuration (joint order)
    rotation_indices: tuple  # the rotation joints, all turned together
    speeds: tuple = (0.2, 0.5, 1.0)
    sweep: float = math.pi / 2

    def __post_init__(self):
        if not self.speeds or any(not (math.isfinite(s) and s > 0) for s in self.speeds):
            raise ValueError(f'speeds: expected positive speeds, got {list(self.speeds)}')
        if not (0.0 < self.sweep <= 4.0 * math.pi):
            raise ValueError(f'sweep: must be in (0, 4 pi], got {self.sweep!r}')

    @property
    def segments(self) -> list[tuple[float, float, float]]:
        """(signed speed, turn at its start, turn at its end) of each sweep, in order."""
        out = []
        for s in self.speeds:
            out += [(s, 0.0, self.sweep), (-s, self.sweep, 0.0)]
        return out

    def turned(self, start, turn: float) -> np.ndarray:
        """Joints with every rotation of ``start`` turned by ``turn`` (rad)."""
        q = np.asarray(start, dtype=float).copy()
        for i in self.rotation_indices:
            q[i] += turn
        return q


@dataclass
class FrictionResult:
    """Result of one identification (OptimizeResult-like): success, message and figures."""

    success: bool
    message: str
    names: list = field(default_factory=list)
    coulomb: np.ndarray | None = None          # N·m
    viscous: np.ndarray | None = None          # N·m·s/rad
    holding: np.ndarray | None = None          # N·m, the tubes' torques on the drives
    coulomb_std: np.ndarray | None = None
    viscous_std: np.ndarray | None = None
    residual_rms: np.ndarray | None = None     # N·m, per drive
    samples: list = field(default_factory=list)   # per drive: (forward, backward)

    def as_dict(self) -> dict:
        """Return the figures (SI) for the file and for reports."""
        out = {'success': self.success, 'message': self.message, 'joint_names': list(self.names),
               'samples_forward_backward': [list(s) for s in self.samples]}
        for key, value in (('coulomb_friction', self.coulomb), ('viscous_friction', self.viscous),
                           ('holding_torque', self.holding), ('coulomb_std', self.coulomb_std),
                           ('viscous_std', self.viscous_std),
                           ('residual_rms', self.residual_rms)):
            if value is not None:
                out[key] = [float(v) for v in value]
        return out


def fit_friction(velocities, efforts, names, min_speed: float = 0.05,
                 min_samples: int = 50, min_speed_spread: float = 0.2) -> FrictionResult:
    """Regress each drive's effort on (1, sign v, v) over the samples where it turned.

    ``velocities`` (rad/s) and ``efforts`` (N·m): (N, n) arrays of the rotation drives'
    measured values, one row a joint state; ``names``: the n joint names. Samples slower than
    ``min_speed`` are left out (at rest static friction is anywhere within its breakaway).
    A drive needs ``min_samples`` samples in each direction and speeds whose spread (their
    standard deviation over their mean) is at least ``min_speed_spread``, else b cannot be
    told from c. Returns ``success`` False with the reason, never raises for bad data.
    """
    v = np.asarray(velocities, dtype=float)
    e = np.asarray(efforts, dtype=float)
    n = len(names)
    if v.ndim != 2 or v.shape != e.shape or v.shape[1] != n:
        return FrictionResult(False, f'velocities {v.shape} and efforts {e.shape} must both be '
                                     f'(samples, {n})', list(names))
    coulomb, viscous, holding, c_std, b_std, rms, counts, problems = ([] for _ in range(8))
    for i, name in enumerate(names):
        vi, ei = v[:, i], e[:, i]
        keep = np.isfinite(vi) & np.isfinite(ei) & (np.abs(vi) > min_speed)
        vi, ei = vi[keep], ei[keep]
        forward, backward = int(np.sum(vi > 0)), int(np.sum(vi < 0))
        counts.append((forward, backward))
        if min(forward, backward) < min_samples:
            problems.append(f'{name}: {forward} samples turning forward and {backward} back '
                            f'faster than {min_speed} rad/s (need {min_samples} each)')
            continue
        speed = np.abs(vi)
        spread = float(np.std(speed) / np.mean(speed))
        if spread < min_speed_spread:
            problems.append(f'{name}: speeds {np.mean(speed):.3f} +- {np.std(speed):.3f} rad/s '
                            f'too alike to separate viscous from Coulomb friction (spread '
                            f'{spread:.2f} < {min_speed_spread})')
            continue
        a = np.column_stack([np.ones_like(vi), np.sign(vi), vi])
        x, *_ = np.linalg.lstsq(a, ei, rcond=None)
        residual = ei - a @ x
        dof = max(len(ei) - 3, 1)
        sigma2 = float(residual @ residual) / dof
        cov = sigma2 * np.linalg.inv(a.T @ a)
        holding.append(x[0])
        coulomb.append(x[1])
        viscous.append(x[2])
        c_std.append(math.sqrt(cov[1, 1]))
        b_std.append(math.sqrt(cov[2, 2]))
        rms.append(math.sqrt(sigma2))
        for label, value, std in (('Coulomb', x[1], c_std[-1]), ('viscous', x[2], b_std[-1])):
            if value < -3.0 * std:
                problems.append(f'{name}: {label} friction {value:.3g} is negative by more '
                                f'than 3 standard errors ({std:.2g}): do the joints turn '
                                'together, is the effort sign right?')
    if problems:
        return FrictionResult(False, 'friction not identified: ' + '; '.join(problems),
                              list(names), samples=counts)
    result = FrictionResult(True, '', list(names), np.maximum(coulomb, 0.0),
                            np.maximum(viscous, 0.0), np.array(holding), np.array(c_std),
                            np.array(b_std), np.array(rms), counts)
    result.message = ', '.join(
        f'{name}: Coulomb {c * 1e3:.3f} +- {cs * 1e3:.3f} mN·m, viscous {b * 1e3:.3f} +- '
        f'{bs * 1e3:.3f} mN·m·s/rad' for name, c, cs, b, bs in zip(
            names, result.coulomb, result.coulomb_std, result.viscous, result.viscous_std))
    return result


def save_friction(path, result: FrictionResult, extra: dict | None = None) -> Path:
    """Write a successful identification to ``path`` (YAML), atomically; return the path."""
    if not result.success:
        raise ValueError('only a successful identification is saved')
    return write_result_file(path, "Rotation drives' friction (ctr_control.friction_"
                             'identification), written by the friction_identification node.\n'
                             'shape_estimator reads coulomb_friction (N m) and '
                             'viscous_friction (N m s/rad) per joint.',
                             dict(result.as_dict(), **(extra or {})))


def load_friction(path, names) -> tuple[np.ndarray, np.ndarray, dict]:
    """Read a friction file for ``names``; raise ValueError naming the file and the field."""
    path, data = read_result_file(path)
    if list(data.get('joint_names', [])) != list(names):
        raise ValueError(f'{path}: joint_names: {data.get("joint_names")!r}, the model has '
                         f'{list(names)}')
    values = []
    for key in ('coulomb_friction', 'viscous_friction'):
        value = data.get(key)
        if not finite_list(value, len(names), minimum=0.0):
            raise ValueError(f'{path}: {key}: expected {len(names)} finite numbers >= 0, got '
                             f'{value!r}')
        values.append(np.asarray(value, dtype=float))
    return values[0], values[1], data
