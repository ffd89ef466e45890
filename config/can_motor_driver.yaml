# CAN motor driver (ctr_hw_can/can_motor_driver): five CiA 402 drives of the seed-002 robot in
# profile velocity mode, SYNC-driven PDOs, 1 Mbit/s. See docs/ctr_hw_can.md.
# On these machines (no SocketCAN) the simulated amplifiers run in this process on python-can's
# virtual bus. On a robot: interface: socketcan, channel: can0, simulate_amplifiers: false.
can_motor_driver:
  ros__parameters:
    interface: virtual             # python-can interface ('socketcan' for can0 / vcan0)
    channel: ctr_can
    bitrate: 1000000               # bit/s
    # The robot and its bus as data (one place for joint names, limits, scaling, node ids and
    # device descriptions; docs/ctr_hw_can.md): the per-joint arrays (joint_names, node_ids,
    # joint_kinds, scaling, position_min/max, velocity_max, acceleration_max) must then be
    # left out. outer_translation's range is [-0.05, 0.1] m (the operating range).
    robot_description: robot/seed002.yaml
    bus_description: bus/seed002.yaml
    position_gains: [25.0, 25.0, 25.0, 25.0, 25.0]     # 1/s
    # 5 drives x (6-byte RPDO1 + 8-byte TPDO1) + SYNC = 1077 bits/cycle, 1292 with worst-case
    # stuffing: 500 Hz is 65.0 % worst case with heartbeats (the master's too); the limit (70 %)
    # allows 538 Hz.
    # A robot runs 500 Hz; the simulated stack shares two cores with seven other processes,
    # so it runs the motor loop at 250 Hz (32.6 % of the bus).
    motor_loop_rate_hz: 250.0
    bus_load_limit: 0.7
    command_timeout_s: 0.1         # watchdog: teleop publishes at 1 kHz (100 missed set points)
    heartbeat_period_s: 0.1
    # Simulation values. The simulated drives share the driver's process on a shared 2-core
    # machine without a real-time kernel, where start-up stalls of up to 0.4 s were measured;
    # on a robot use heartbeat_timeout_s: 0.35 and feedback_timeout_s: 0.05.
    heartbeat_timeout_s: 1.0
    feedback_timeout_s: 0.2        # simulation on a shared machine: 50 SYNCs at 250 Hz
    startup_timeout_s: 3.0         # per drive (robot: 1.0; simulation under load: 3.0)
    enable_timeout_s: 0.5
    shutdown_timeout_s: 0.5
    drive_lag_s: 0.004
    # The master's heartbeat (0x700 + master_node_id), watched by every drive (0x1016) with the
    # reaction of 0x6007 (1: fault, which quick-stops): a dead master stops the drives.
    # Robot: master_heartbeat_timeout_s 0.3; simulation 2.0 (process stalls, see above: at
    # load 16 the simulated drives saw 1 s without the master's heartbeat).
    master_node_id: 127
    master_heartbeat_period_s: 0.05
    master_heartbeat_timeout_s: 2.0
    abort_connection_option: 1
    # configuration: per SDO response (canopen's client). Robot: 0.3. Simulation: 2.0 (the
    # simulated drives answer from a thread of this process; 30 ms a response was the mean
    # and over 0.5 s the worst seen at load 10-27 on this machine)
    sdo_timeout_s: 2.0
    # Runaway protection (docs/ctr_hw_can.md): measured motion against the commanded
    # velocities; a wrong velocity unit or a broken encoder faults all drives within 20 ms with
    # the robot's values (runaway_window_s 0.02, runaway_relative_tolerance 0.3). Simulation:
    # 0.2 s and 1.0, because the simulated drives share this process on a loaded machine and
    # their sampling instants then jitter by tens of ms (the smoke run tripped at 0.02 / 0.3:
    # measured 0.39 rad/s against commands of 0.70-0.90 rad/s on two drives at once).
    runaway_window_s: 0.2
    runaway_relative_tolerance: 1.0
    runaway_absolute_tolerance: 0.02
    # Following error that faults (rad, m; 0: 2 % of velocity_max x 1 s = 0.06 rad, 0.4 mm,
    # the robot's values). Simulation: wider, since the simulated drives share this process
    # and the machine (stalls of tens of ms showed following errors of 0.066 rad, 0.55 mm).
    following_error_windows: [0.2, 0.2, 0.2, 0.002, 0.002]
    # A lifecycle node: ctr-bringup configures and activates it (config/bringup.yaml, lifecycle:
    # true). auto_enable: true makes it configure and activate itself at start (no lifecycle
    # manager, e.g. the node run on its own).
    auto_enable: false
    fault_on_error_frame: true
    simulate_amplifiers: true
    # the simulated amplifiers (and the truth stream, /sim/true_joint_states, on a thread of
    # its own) stand in for hardware, which no controller preempts: above teleop's loop (80,
    # haptic_sim's servo thread), below the motor loop (90); at the normal scheduler they
    # starved on a loaded machine and ran old velocity commands for tenths of a second
    # (joints 0.5 rad off their set points, docs/architecture.md)
    sim_thread_priority: 85
    sim_time_constants_s: [0.004, 0.004, 0.004, 0.004, 0.004]
    sim_acceleration_limits: [30.0, 30.0, 30.0, 0.4, 0.4]
    sim_quick_stop_decelerations: [75.0, 75.0, 75.0, 1.0, 1.0]
    # Start inside the stable operating workspace (alpha_2 = tube2 - tube1 in [1.6, 2 pi - 1.6],
    # l_3 = tube3_translation - outer_translation >= 15 mm; docs/ctr_models_mechanics.md).
    sim_initial_positions: [0.0, 3.141592653589793, 0.0, 0.0, 0.015]
    sim_sync_timeout_s: 1.0        # simulated drives fault after this long without SYNC/RPDO
    sim_factory_defaults: true     # simulated drives start in factory settings: configured by SDO
    true_state_rate_hz: 250.0
    diagnostics_period_s: 1.0
    # Real-time settings of the motor-loop thread (docs/architecture.md, "Real-time settings"):
    # SCHED_FIFO priority (0: normal scheduler), CPUs ([-1]: all), mlockall. Refused settings
    # are one WARN each at start; the loop then runs without them.
    thread_priority: 90
    cpu_affinity: [-1]
    lock_memory: false
