"""Numerical core of the concentric tube robot stack (no ROS imports).

Modules: ``tubeset`` (tube-set files), ``mechanics`` (torsionally compliant
reference model, seed 000 eqs 4-7), ``fast_model`` (Euler-angle model seeded by
base torque, seed 000 eqs 8-17), ``fourier`` / ``ik`` / ``rls`` /
``registration`` (seed 002), ``cli`` (the ``ctr-models`` command).
"""
