"""rclpy utilities shared by the nodes of the CTR stack.

``params`` (declared-once parameters, parameter-file validation; no rclpy at
import), ``node_runner`` (``run_node``: start, spin, stop safely),
``diagnostics`` (``/diagnostics`` helpers), ``loop_stats`` (deadline loop
statistics; no rclpy).
"""
