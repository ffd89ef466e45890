"""CAN-bus motor driver for the CTR stack: CANopen CiA 402 over python-can.

The library modules (``cia402``, ``codec``, ``busload``, ``config``, ``position_loop``,
``driver``, ``sim_amplifier``, ``virtual_rig``, ``runner``, ``bench``, ``cli``) never import
rclpy; only ``driver_node`` and ``sim_amplifier_node`` do.
"""
