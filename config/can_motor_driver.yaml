# CAN motor driver (ctr_hw_can/can_motor_driver): five CiA 402 drives of the seed-002 robot in
# profile velocity mode, SYNC-driven PDOs, 1 Mbit/s. See docs/ctr_hw_can.md.
# On these machines (no SocketCAN) the simulated amplifiers run in this process on python-can's
# virtual bus. On a robot: interface: socketcan, channel: can0, simulate_amplifiers: false.
can_motor_driver:
  ros__parameters:
    interface: virtual             # python-can interface ('socketcan' for can0 / vcan0)
    channel: ctr_can
    bitrate: 1000000               # bit/s
    joint_names: [tube1_rotation, tube2_rotation, tube3_rotation, outer_translation, tube3_translation]
    node_ids: [1, 2, 3, 4, 5]
    joint_kinds: [rotation, rotation, rotation, translation, translation]
    # Scaling: rotation counts/rad = counts_per_rev * gear / (2 pi); translation counts/m =
    # counts_per_rev * gear / pitch. Assumed lab values (the seed gives none).
    encoder_counts_per_rev: [4096.0, 4096.0, 4096.0, 4096.0, 4096.0]
    gear_ratios: [19.0, 19.0, 19.0, 1.0, 1.0]
    lead_screw_pitches_m: [0.0, 0.0, 0.0, 0.002, 0.002]
    position_offsets: [0.0, 0.0, 0.0, 0.0, 0.0]       # joint value at encoder count 0
    # Limits enforced in the driver (rad, m). Translations: insertion z in [0, 0.1] m
    # (ctr_models.joints), tube 3 carriage z + l_3 with l_3 <= 86.39 mm (Table I).
    # Rotations: the tubes have no cable wrap, and following a path around the robot's axis
    # (seed 002's square is centred on it) winds the assembly rotation one turn per lap, so the
    # rotation limits are wide (+-1000 rad); they guard against runaway, not against wrap.
    position_min: [-1000.0, -1000.0, -1000.0, 0.0, 0.0]
    position_max: [1000.0, 1000.0, 1000.0, 0.1, 0.18639]
    velocity_max: [3.0, 3.0, 3.0, 0.02, 0.02]          # rad/s, m/s
    acceleration_max: [15.0, 15.0, 15.0, 0.2, 0.2]     # rad/s^2, m/s^2
    position_gains: [25.0, 25.0, 25.0, 25.0, 25.0]     # 1/s
    # 5 drives x (6-byte RPDO1 + 8-byte TPDO1) + SYNC = 1077 bits/cycle, 1292 with worst-case
    # stuffing: 500 Hz is 65.0 % worst case with heartbeats; the limit (70 %) allows 539 Hz.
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
    startup_timeout_s: 1.0         # per drive
    enable_timeout_s: 0.5
    shutdown_timeout_s: 0.5
    drive_lag_s: 0.004
    auto_enable: true              # simulation: enable once started (a robot: use ~/enable)
    fault_on_error_frame: true
    simulate_amplifiers: true
    # the simulated amplifiers stand in for hardware, which no controller preempts: above
    # teleop (80), below the motor loop (90); at the normal scheduler they starved on a
    # loaded machine and ran old velocity commands for tenths of a second (joints 0.5 rad
    # off their set points, docs/architecture.md)
    sim_thread_priority: 85
    sim_time_constants_s: [0.004, 0.004, 0.004, 0.004, 0.004]
    sim_acceleration_limits: [30.0, 30.0, 30.0, 0.4, 0.4]
    sim_quick_stop_decelerations: [75.0, 75.0, 75.0, 1.0, 1.0]
    # Start inside the stable operating workspace (alpha_2 = tube2 - tube1 in [1.6, 2 pi - 1.6],
    # l_3 = tube3_translation - outer_translation >= 15 mm; docs/ctr_models_mechanics.md).
    sim_initial_positions: [0.0, 3.141592653589793, 0.0, 0.0, 0.015]
    sim_sync_timeout_s: 1.0        # simulated drives fault after this long without SYNC/RPDO
    true_state_rate_hz: 250.0
    diagnostics_period_s: 1.0
    # Real-time settings of the motor-loop thread (docs/architecture.md, "Real-time settings"):
    # SCHED_FIFO priority (0: normal scheduler), CPUs ([-1]: all), mlockall. Refused settings
    # are one WARN each at start; the loop then runs without them.
    thread_priority: 90
    cpu_affinity: [-1]
    lock_memory: false
