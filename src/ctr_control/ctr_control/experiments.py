"""Seed 002's square experiment, closed loop, without ROS (``ctr-experiment square``).

The same library objects the nodes run, stepped in simulated time:

- goal: the square of seed 002 (40 mm side, centred at (0, 0, 210) mm, 16 mm/s, tip
  direction +z), sampled at the teleoperation rate (1 kHz);
- :class:`ctr_control.teleop.TeleopController` (IK on the Fourier model, velocity limits);
- motors: first-order lag towards the set points (time constant a parameter; 0 = ideal);
- the robot: :class:`ctr_control.sim_robot.SimulatedRobot`, the mechanics model of the
  perturbed "true" tube set, sampled by the simulated EM tracker at 240 Hz;
- :class:`ctr_control.ingest.TipPositionFilter` and, when adapting,
  :class:`ctr_models.rls.FourierModelEstimator` (eqs 4-7), whose newest model the
  teleoperation controller uses from the next cycle on.

The path error is |true tip - goal| at each tracker sample, reported per lap (seed 002,
Fig. 5: up to 8 mm without adaptation, never more than 3 mm with it).
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass, field
import json
from pathlib import Path
import sys
import time

import numpy as np

from ctr_common.paths import resolve_config_path
from ctr_control.ingest import RigidTransform, TipPositionFilter
from ctr_control.sim_robot import SensorNoise, SimulatedRobot
from ctr_control.teleop import TeleopController
from ctr_models.fourier import FourierModel
from ctr_models.ik import IKSolver
from ctr_models.joints import seed002_joint_map
from ctr_models.mechanics import MechanicsModel
from ctr_models.rls import FourierModelEstimator
from ctr_models.trajectories import SquareTrajectory
from ctr_models.tubeset import load_tubeset


@dataclass(frozen=True)
class ExperimentSettings:
    """Rates, noise and estimator settings of one run."""

    laps: int = 5
    adapt: bool = True
    teleop_rate_hz: float = 1000.0
    em_rate_hz: float = 240.0
    motor_time_constant_s: float = 0.0
    em_position_std: float = 5e-4
    sigma: float = 0.1
    forgetting: float = 1.0
    max_velocity: tuple = (1.5, 1.5, 1.5, 0.03, 0.03)
    seed: int = 0


@dataclass
class ExperimentResult:
    """Path error per lap (m) and what the loop did."""

    lap_max_error: list = field(default_factory=list)
    lap_rms_error: list = field(default_factory=list)
    rls_updates: int = 0
    ik_failures: int = 0
    holds: int = 0
    failed_solves: int = 0
    wall_time_s: float = 0.0

    def as_dict(self) -> dict:
        """Return the figures, errors in mm, for JSON output."""
        return {'lap_max_error_mm': [e * 1e3 for e in self.lap_max_error],
                'lap_rms_error_mm': [e * 1e3 for e in self.lap_rms_error],
                'rls_updates': self.rls_updates, 'ik_failures': self.ik_failures,
                'holds': self.holds, 'failed_solves': self.failed_solves,
                'wall_time_s': self.wall_time_s}


def run_square_experiment(model: FourierModel, robot: SimulatedRobot,
                          trajectory: SquareTrajectory,
                          settings: ExperimentSettings) -> ExperimentResult:
    """Run the closed loop for ``settings.laps`` laps; return the per-lap path errors."""
    dt = 1.0 / settings.teleop_rate_hz
    em_every = max(1, round(settings.teleop_rate_hz / settings.em_rate_hz))
    teleop = TeleopController(model, dt, settings.max_velocity)
    estimator = FourierModelEstimator(model, sigma=settings.sigma,
                                      forgetting=settings.forgetting)
    tip_filter = TipPositionFilter(measurement_std=max(settings.em_position_std, 1e-6))
    direction = trajectory.unit_direction()
    # Start where the nominal model puts the first goal (the operator starts on the path).
    # (an offline solve with its own generous time cap: teleop's cap of 0.5 ms holds for a
    # whole cold start, all its attempts together)
    start = IKSolver(model, max_iterations=200, time_limit_s=1.0).solve(
        trajectory.position(0.0), direction)
    joints = start.joints.copy()
    teleop.set_measured_joints(joints)
    teleop.engage()
    alpha = 1.0 if settings.motor_time_constant_s <= 0 else \
        1.0 - np.exp(-dt / settings.motor_time_constant_s)
    steps_per_lap = int(round(trajectory.period / dt))
    result = ExperimentResult()
    clock = time.perf_counter()
    errors: list[float] = []
    for k in range(settings.laps * steps_per_lap):
        t = k * dt
        goal = trajectory.position(t)
        command = teleop.step(t, goal, direction, t)
        joints = joints + alpha * (command.positions - joints)
        if k % em_every == 0:
            if robot.update(joints) is None:
                errors.append(float(np.linalg.norm(robot.tip_position - goal)))
                position, _ = robot.em_sample()
                if tip_filter.update(t, robot.tracker_to_base.apply(position)) is None \
                        and settings.adapt:
                    if estimator.update(joints, tip_filter.position):
                        result.rls_updates += 1
                        teleop.set_model(estimator.current_model())
        if (k + 1) % steps_per_lap == 0:
            lap = np.array(errors)
            result.lap_max_error.append(float(lap.max()))
            result.lap_rms_error.append(float(np.sqrt(np.mean(lap ** 2))))
            errors = []
    result.ik_failures = teleop.counters.ik_failures
    result.holds = teleop.counters.holds
    result.failed_solves = robot.failed_solves
    result.wall_time_s = time.perf_counter() - clock
    return result


def build_robot(true_tubeset: Path, step: float, settings: ExperimentSettings) -> SimulatedRobot:
    """Build the simulated robot of a tube-set file, with the experiment's tracker noise."""
    tubeset = load_tubeset(true_tubeset)
    return SimulatedRobot(MechanicsModel(tubeset, step=step), seed002_joint_map(tubeset),
                          RigidTransform(), SensorNoise(em_position_std=settings.em_position_std),
                          seed=settings.seed)


def main(argv=None) -> int:
    """Entry point of ``ctr-experiment``."""
    parser = argparse.ArgumentParser(prog='ctr-experiment', description=__doc__.split('\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    square = sub.add_parser('square', help="seed 002's square, with and without adaptation")
    square.add_argument('--model', type=resolve_config_path,
                        default='models/seed002_fourier_q2.json',
                        help='offline Fourier model (relative: the config directory)')
    square.add_argument('--true-tubes', type=resolve_config_path,
                        default='tubesets/seed002_three_tube_simulated_truth.yaml',
                        help='tube set of the simulated robot (relative: the config directory)')
    square.add_argument('--laps', type=int, default=5)
    square.add_argument('--step', type=float, default=2e-3, help='mechanics step (m)')
    square.add_argument('--motor-time-constant', type=float, default=0.0)
    square.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    if args.laps < 1:
        parser.error('--laps must be >= 1')
    try:
        model = FourierModel.load(args.model)
    except ValueError as exc:
        print(f'ctr-experiment: error: {exc}', file=sys.stderr)
        return 2
    report = {}
    for adapt in (False, True):
        settings = ExperimentSettings(laps=args.laps, adapt=adapt,
                                      motor_time_constant_s=args.motor_time_constant)
        robot = build_robot(args.true_tubes, args.step, settings)
        result = run_square_experiment(model, robot, SquareTrajectory(), settings)
        report['adaptive' if adapt else 'fixed'] = result.as_dict()
        if not args.json:
            label = 'with adaptation   ' if adapt else 'without adaptation'
            laps = ', '.join(f'{m:.2f}' for m in result.as_dict()['lap_max_error_mm'])
            rms = ', '.join(f'{m:.2f}' for m in result.as_dict()['lap_rms_error_mm'])
            print(f'{label}: max path error per lap [mm]: {laps}')
            print(f'{"":18s}  rms path error per lap [mm]: {rms}')
            print(f'{"":18s}  RLS updates {result.rls_updates}, IK failures '
                  f'{result.ik_failures}, wall time {result.wall_time_s:.1f} s')
    if args.json:
        print(json.dumps(report))
    return 0


if __name__ == '__main__':
    sys.exit(main())
