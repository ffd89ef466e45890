"""Kinetostatic model of concentric push-pull robots (seed 001) and its fast solver.

Main entry points: :func:`cppr_solver.case.load_case` and :class:`cppr_solver.solver.CpprSolver`.
The package imports no ROS module except :mod:`cppr_solver.shape_service_node`.
"""
