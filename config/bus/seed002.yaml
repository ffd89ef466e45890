# The CAN bus of the seed-002 robot as data (like ros2_canopen's bus.yml): per drive its node
# id, joint, device description (EDS/DCF), expected identity, feedback PDO and velocity unit.
# Read by the CAN driver and the simulated amplifiers (parameter bus_description), through
# ctr_hw_can.description; the joints themselves are in config/robot/seed002.yaml.
#
# defaults apply to every drive; a drive's own keys override them. Keys:
#   device: EDS/DCF path (relative: config/); identity (0x1018) defaults to the EDS's
#     VendorNumber / ProductNumber; give vendor_id / product_code / revision to pin them.
#   feedback: TPDO1 objects (statusword 0x6041 and position 0x6064 first; 0x6077 torque actual
#     in per mille of 0x6076: 8 bytes, the bus load of docs/ctr_hw_can.md).
#   velocity_unit: inc/s or rpm, velocity_exponent: 10^n (EPOS4: rpm, -3 for 0.001 rpm);
#     configure_velocity_unit: false for a drive whose unit cannot be written (then it is
#     read and compared where 0x60A9 exists, else assumed: the runaway check is the net).
#   rated_torque_mNm: write 0x6076 (omit: read it from the drive).
bus:
  master_node_id: 127
  defaults:
    device: devices/cia402_velocity_drive.eds
    feedback: [0x6041, 0x6064, 0x6077]
    velocity_unit: inc/s
    velocity_exponent: 0
    configure_velocity_unit: true
  drives:
    - {joint: tube1_rotation, node_id: 1}
    - {joint: tube2_rotation, node_id: 2}
    - {joint: tube3_rotation, node_id: 3}
    - {joint: outer_translation, node_id: 4}
    - {joint: tube3_translation, node_id: 5}
