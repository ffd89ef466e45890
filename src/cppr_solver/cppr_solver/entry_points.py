"""Console-script entry point of the CPPR shape service (stop handlers before casadi loads).

See :func:`ctr_common.node_runner.node_main`.
"""
from ctr_common.node_runner import node_main

cppr_shape_service = node_main('cppr_solver.shape_service_node')
