"""``can_motor_driver``: the CAN motor driver as a ROS 2 node (thin wrapper over MotorDriver).

Subscribes ``/ctr/joint_command`` (sensor_msgs/JointState: position set points and velocity
feed-forward, by joint name; best effort, depth 1: only the newest matters). Publishes
``/ctr/joint_states`` (sensor_msgs/JointState from the motor counts, stamped with the SYNC
that sampled them, at the motor-loop rate, sensor-data QoS), ``/diagnostics`` (driver state
and faults, bus load and counters, loop timing, one status per drive) and, with
``simulate_amplifiers``, ``/sim/true_joint_states`` (the simulated drives' exact positions).
Services (std_srvs/Trigger): ``~/estop``, ``~/reset``, ``~/enable``, ``~/disable``.

The motor loop runs on its own thread (:class:`ctr_hw_can.runner.MotorLoopRunner`); with
``simulate_amplifiers`` the simulated drives run on another thread on the same bus.
On SIGINT/SIGTERM (``run_node`` calls :meth:`CanMotorDriverNode.on_shutdown`) velocities
ramp to zero and the drives are disabled before the process exits.
"""
from __future__ import annotations

from dataclasses import replace
import sys
import threading
import time

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ctr_common.diagnostics import ERROR, OK, WARN, DiagnosticsTimer, make_status, rate_diagnostic
from ctr_common.loop_stats import RateWindow
from ctr_common.node_runner import run_node
from ctr_common.params import ParameterError, declare_parameters
from ctr_common.qos import COMMAND_QOS
from ctr_common.realtime import apply_realtime, describe_current_thread
from ctr_hw_can.busload import BusLoadError
from ctr_hw_can.config import ConfigError, driver_config_from_parameters, dynamics_from_parameters
from ctr_hw_can.description import DescriptionError, described_joints
from ctr_hw_can.driver import CommandError, JointSample, MotorDriver, Phase
from ctr_hw_can.node_common import BaseTorqueInput, joint_state, open_bus, torque_models
from ctr_hw_can.ros_parameters import DRIVER_DEFAULTS, DRIVER_PARAMETERS
from ctr_hw_can.runner import MotorLoopRunner
from ctr_hw_can.sim_amplifier import SimulatedAmplifierBank

PERIOD_WINDOW = 4096


class CanMotorDriverNode(Node):
    """ROS 2 wrapper of :class:`ctr_hw_can.driver.MotorDriver` (see the module docstring)."""

    NODE_NAME = 'can_motor_driver'
    PARAMETERS = DRIVER_PARAMETERS
    # After the stop: take set points still queued (teleop's final zero-velocity one) before
    # ramping down (ctr_common.node_runner).
    DRAIN_ON_STOP_S = 0.05

    def __init__(self, parameter_overrides=None):
        super().__init__(self.NODE_NAME, parameter_overrides=parameter_overrides or [])
        p = self.params = declare_parameters(self, self.PARAMETERS)
        values = vars(p)
        try:
            self.config = driver_config_from_parameters(values)
            if p.robot_description:
                joints, drives, master = described_joints(values, DRIVER_DEFAULTS)
                self.config = replace(self.config, joints=joints, drives=drives,
                                      master_node_id=master).validate()
            dynamics = dynamics_from_parameters(values, self.config.joints)
        except ConfigError as error:
            raise ParameterError(error.field, error.reason) from None
        except DescriptionError as error:
            raise ParameterError(error.field, f'{error.path}: {error.reason}') from None
        # echoes of its own frames: each SYNC stamped with its send time, not a stamp read
        # before a send that a preemption may delay
        self.bus = open_bus(self.config.interface, self.config.channel, self.config.bitrate,
                            receive_own_messages=True)
        self.sim_bus = None
        self.bank = None
        try:
            self.driver = MotorDriver(self.config, self.bus)
        except BusLoadError as error:
            self.bus.shutdown()
            raise ParameterError(error.field, error.reason) from None
        if p.simulate_amplifiers:
            self.sim_bus = open_bus(self.config.interface, self.config.channel,
                                    self.config.bitrate)
            self.bank = SimulatedAmplifierBank.for_joints(
                self.sim_bus, self.config.joints, dynamics, sync_timeout_s=p.sim_sync_timeout_s,
                factory_defaults=p.sim_factory_defaults,
                torque=torque_models(p, self.config.joints))
        self.commands_rejected_text = ''
        self._last_command: JointState | None = None    # the newest accepted set point
        self._loop_rate = RateWindow()
        self.states_pub = self.create_publisher(JointState, '/ctr/joint_states',
                                                qos_profile_sensor_data)
        self.create_subscription(JointState, '/ctr/joint_command', self._on_command, COMMAND_QOS)
        for name, handler in (('~/estop', self.driver.estop), ('~/reset', self.driver.reset),
                              ('~/enable', self.driver.enable),
                              ('~/disable', self.driver.disable)):
            self.create_service(Trigger, name, self._trigger(name, handler))
        if self.bank is not None:
            self.true_pub = self.create_publisher(JointState, '/sim/true_joint_states',
                                                  qos_profile_sensor_data)
            self.create_timer(1.0 / p.true_state_rate_hz, self._publish_true_states)
            self.torques = BaseTorqueInput(self, self.bank, self.config.joints)
        self.create_timer(0.1, self._log_events)
        DiagnosticsTimer(self, self._diagnostics, p.diagnostics_period_s)
        self._realtime = (p.thread_priority, p.cpu_affinity, p.lock_memory)
        self.realtime_problems: list[str] = []
        self.loop_scheduling = 'not started'
        # 4096 periods of statistics, as every loop of the stack (ctr_common.loop_stats): the
        # diagnostics describe the last 16 s at 250 Hz, not the start-up minutes ago
        self.runner = MotorLoopRunner(self.driver, on_sample=self._publish_sample,
                                      thread_setup=self._setup_loop_thread,
                                      timing_window=PERIOD_WINDOW)
        if self.bank is not None:
            self.bank.power_on()
            self.bank.start(thread_setup=self._setup_sim_thread)
        self.runner.start()
        # configuration by SDO blocks on each response: on a thread of its own, while the
        # motor-loop thread receives (and the executor publishes 'configuring')
        self._bring_up_thread = threading.Thread(target=self._bring_up, name='drive-config',
                                                 daemon=True)
        self._bring_up_thread.start()
        self.get_logger().info(f'{self.driver.bus_load.format()}; interface '
                               f'{self.config.interface} channel {self.config.channel}'
                               + (' with simulated amplifiers' if self.bank else ''))

    def _bring_up(self) -> None:
        ok, message = self.driver.configure()
        if ok:
            self.driver.start()
        else:
            self.get_logger().error(message)

    # --- topics -----------------------------------------------------------------------------

    def _on_command(self, msg: JointState) -> None:
        try:
            self.driver.set_named_command(msg.name, msg.position, msg.velocity)
            self._last_command = msg
        except CommandError as error:
            self.commands_rejected_text = str(error)
            self.get_logger().warning(f'joint command rejected: {error}',
                                      throttle_duration_sec=1.0)

    def _ros_stamp(self, monotonic_time: float):
        age = max(0.0, time.monotonic() - monotonic_time)
        return (self.get_clock().now() - Duration(nanoseconds=int(age * 1e9))).to_msg()

    def _publish_sample(self, sample: JointSample) -> None:
        """Publish /ctr/joint_states (called on the motor-loop thread)."""
        self.states_pub.publish(joint_state(sample.names, sample.positions, sample.velocities,
                                            self._ros_stamp(sample.stamp), sample.efforts))

    def _publish_true_states(self) -> None:
        self.true_pub.publish(joint_state(self.config.joint_names, self.bank.true_positions(),
                                          self.bank.true_velocities(),
                                          self.get_clock().now().to_msg()))

    def _log_events(self) -> None:
        self._log_driver_events()
        if self.runner.error is not None:
            raise RuntimeError(f'motor loop stopped: {self.runner.error!r}')

    # --- services ---------------------------------------------------------------------------

    def _trigger(self, name, handler):
        def serve(_request, response):
            response.success, response.message = handler()
            if response.success:
                self.get_logger().info(f'{name}: {response.message}')
            else:
                self.get_logger().warning(f'{name}: {response.message}')
            return response
        return serve

    # --- diagnostics ------------------------------------------------------------------------

    def _diagnostics(self):
        status = self.driver.status()
        loop = self.runner.timing.summary()
        latencies = self.driver.take_latencies()
        return [self._driver_status(status), self._bus_status(status),
                self._loop_status(loop, latencies)] + [
            self._drive_status(status, drive) for drive in status.drives]

    def _driver_status(self, status):
        if status.faults or status.phase is Phase.FAILED or status.estop_latched:
            level = ERROR
        elif status.watchdog_active or status.phase is not Phase.RUNNING:
            level = WARN
        else:
            level = OK
        if status.phase is Phase.FAILED:
            message = status.startup_error
        elif status.faults:
            message = 'FAULT, motion stopped: ' + '; '.join(f.text() for f in status.faults)
        elif status.estop_latched:
            message = 'e-stop latched (call ~/reset)'
        elif status.watchdog_active and status.all_enabled:
            message = 'no fresh set point: holding (command watchdog)'
        else:
            message = (f'{status.phase.value}, drives '
                       + ('enabled' if status.all_enabled else 'disabled'))
        values = {'phase': status.phase.value, 'enabled': status.all_enabled,
                  'estop_latched': status.estop_latched,
                  'watchdog_active': status.watchdog_active,
                  'watchdog_trips': status.counters.watchdog_trips,
                  'setpoints_clipped': status.counters.setpoints_clipped,
                  'commands_rejected': status.counters.commands_rejected,
                  'last_rejected_command': self.commands_rejected_text}
        if self.bank is not None:
            values['sim_load_torque'] = self.torques.status_note()
        return make_status(f'{self.NODE_NAME}: driver', level, message, values)

    def _bus_status(self, status):
        bus_faults = [f for f in status.faults if f.node_id is None]
        values = {'interface': self.config.interface, 'channel': self.config.channel,
                  'bitrate': self.config.bitrate,
                  'load_nominal': status.bus_load.load,
                  'load_worst_case': status.bus_load.load_worst,
                  'load_limit': status.bus_load.limit, 'load_from_frames': status.measured_load,
                  'frames_sent': status.counters.frames_sent,
                  'frames_received': status.counters.frames_received,
                  'send_errors': status.counters.send_errors,
                  'error_frames': status.counters.error_frames,
                  'last_frame_error': status.last_frame_error}
        values.update({f'frames_rejected_{k}': v for k, v in status.frame_errors.items()})
        message = ('; '.join(f.text() for f in bus_faults) if bus_faults else
                   f'{100 * status.bus_load.load_worst:.1f} % worst-case load')
        return make_status(f'{self.NODE_NAME}: bus', ERROR if bus_faults else OK, message,
                           values)

    def _loop_status(self, loop, latencies):
        values = {'rate_configured_hz': loop.configured_rate_hz,
                  'rate_achieved_hz': loop.achieved_rate_hz, 'cycles': loop.cycles,
                  'overruns': loop.overruns, 'cycle_time_median_s': loop.cycle_median_s,
                  'cycle_time_p99_s': loop.cycle_p99_s, 'cycle_time_max_s': loop.cycle_max_s,
                  'period_median_s': loop.period_median_s, 'period_window': PERIOD_WINDOW,
                  'scheduling': self.loop_scheduling,
                  'realtime_refused': '; '.join(self.realtime_problems),
                  'period_p99_s': loop.period_p99_s, 'period_max_s': loop.period_max_s}
        if latencies:
            ordered = sorted(latencies)
            values['command_to_frame_median_s'] = ordered[len(ordered) // 2]
            values['command_to_frame_max_s'] = ordered[-1]
        # the rate over the last diagnostics period, not since start: a loop that slows down
        # now must not hide behind a good past
        rate = self._loop_rate.update(loop.cycles, time.monotonic())
        values['rate_in_window_hz'] = rate
        level, rate_text = rate_diagnostic(rate, loop.configured_rate_hz)
        return make_status(f'{self.NODE_NAME}: motor loop', level,
                           f'{rate_text}, {loop.overruns} overruns since start', values)

    def _drive_status(self, status, drive):
        faults = [f for f in status.faults if f.node_id == drive.node_id]
        values = {'node_id': drive.node_id, 'nmt_state': drive.nmt_state,
                  'drive_state': drive.drive_state, 'position': drive.position,
                  'velocity': drive.velocity, 'velocity_command': drive.command,
                  'heartbeat_age_s': drive.heartbeat_age_s}
        values.update({'configured': drive.configured, 'effort': drive.effort,
                       'following_error': drive.following_error})
        message = '; '.join(f'{f.kind}: {f.detail}' for f in faults) or drive.drive_state
        level = ERROR if faults else OK
        if not faults and (not drive.configured or drive.nmt_state != 'operational'):
            level = WARN
            message = ('not configured' if not drive.configured
                       else f'NMT {drive.nmt_state}') + f' ({drive.drive_state})'
        return make_status(f'{self.NODE_NAME}: drive {drive.name}', level, message, values,
                           hardware_id=f'canopen node {drive.node_id}')

    # --- shutdown ---------------------------------------------------------------------------

    def on_shutdown(self) -> None:
        """Ramp to zero, disable the drives, stop the threads, close the bus."""
        self.driver.request_shutdown()
        self._log_last_command()
        limit = time.monotonic() + self.config.shutdown_timeout_s + \
            self.config.enable_timeout_s + 0.5
        while not self.driver.stopped and self.runner.running and time.monotonic() < limit:
            time.sleep(self.config.period_s)
        self.runner.stop()
        if not self.driver.stopped:             # loop dead or drives not answering
            self.driver.stop_now()
        self._log_driver_events()
        if self.bank is not None:
            self.bank.stop()
            self.sim_bus.shutdown()
        self.bus.shutdown()

    def _log_last_command(self) -> None:
        msg = self._last_command
        if msg is None:
            self.get_logger().info('shutdown: no set point was received')
            return
        speed = max((abs(v) for v in msg.velocity), default=0.0)
        self.get_logger().info(f'shutdown: last set point received has stamp '
                               f'{msg.header.stamp.sec}.{msg.header.stamp.nanosec:09d}, '
                               f'largest velocity {speed:.3g}')

    def _setup_sim_thread(self) -> None:
        """On the simulated amplifiers' thread: their priority (hardware's stand-in)."""
        p = self.params
        for problem in apply_realtime(p.sim_thread_priority, p.cpu_affinity, False):
            self.get_logger().warning(f'simulated amplifiers: {problem}')

    def _setup_loop_thread(self) -> None:
        """On the motor-loop thread: its real-time priority, CPUs, memory lock."""
        self.realtime_problems = apply_realtime(*self._realtime)
        self.loop_scheduling = describe_current_thread()
        for problem in self.realtime_problems:   # one WARN each, at start (rclpy's logger is
            self.get_logger().warning(f'motor loop: {problem}')   # thread-safe)

    def _log_driver_events(self) -> None:
        # rclpy fixes a call site's severity at its first call: one call per level
        logger = self.get_logger()
        for _, level, text in self.driver.drain_events():
            if level == 'error':
                logger.error(text)
            elif level == 'warn':
                logger.warning(text)
            else:
                logger.info(text)


def main(args=None) -> int:
    """Entry point of ``can_motor_driver``."""
    # The motor loop, the simulated drives and the executor share one interpreter: with
    # CPython's default 5 ms GIL switch interval a waking motor-loop thread can wait a whole
    # 5 ms behind a busy executor; 0.5 ms bounds that wait to a fraction of a motor cycle.
    sys.setswitchinterval(5e-4)
    return run_node(CanMotorDriverNode, args)


if __name__ == '__main__':
    sys.exit(main())
