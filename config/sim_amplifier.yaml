# Simulated amplifiers as their own node (ctr_hw_can/sim_amplifier), for machines with SocketCAN:
#   ip link add dev vcan0 type vcan && ip link set up vcan0
# then run can_motor_driver with interface: socketcan, channel: vcan0, simulate_amplifiers: false.
# Node ids and scaling must match config/can_motor_driver.yaml.
sim_amplifier:
  ros__parameters:
    interface: socketcan
    channel: vcan0
    bitrate: 1000000
    joint_names: [tube1_rotation, tube2_rotation, tube3_rotation, outer_translation, tube3_translation]
    node_ids: [1, 2, 3, 4, 5]
    joint_kinds: [rotation, rotation, rotation, translation, translation]
    encoder_counts_per_rev: [4096.0, 4096.0, 4096.0, 4096.0, 4096.0]
    gear_ratios: [19.0, 19.0, 19.0, 1.0, 1.0]
    lead_screw_pitches_m: [0.0, 0.0, 0.0, 0.002, 0.002]
    position_offsets: [0.0, 0.0, 0.0, 0.0, 0.0]
    sim_time_constants_s: [0.004, 0.004, 0.004, 0.004, 0.004]
    sim_acceleration_limits: [30.0, 30.0, 30.0, 0.4, 0.4]
    sim_quick_stop_decelerations: [75.0, 75.0, 75.0, 1.0, 1.0]
    # Start inside the stable operating workspace (alpha_2 = tube2 - tube1 in [1.6, 2 pi - 1.6],
    # l_3 = tube3_translation - outer_translation >= 15 mm; docs/ctr_models_mechanics.md).
    sim_initial_positions: [0.0, 3.141592653589793, 0.0, 0.0, 0.015]
    sim_sync_timeout_s: 0.25       # drives fault when enabled without SYNC this long (shared
                                   # machines stall processes for 100+ ms under load)
    true_state_rate_hz: 250.0
    diagnostics_period_s: 1.0
