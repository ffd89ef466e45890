"""Numbers reported in seed 001, and the derivation of the Case 2 case file.

Used by the tests, the benchmark and the documentation to compare with the paper.
"""
from __future__ import annotations

import math

import numpy as np

from cppr_solver.fea import backbone_arc_sweep, fit_backbone_sweep, taper_profile

__all__ = ['CASE1_DEFLECTION_IN_PLANE', 'CASE1_DEFLECTION_OUT_OF_PLANE', 'CASE1_TIMES_S',
           'CASE2_TIMES_S', 'CASE3_TIMES_S', 'PAPER_LOAD_N', 'case2_profiles']

#: Sec. IV-B: "a 50g weight (~0.49N)".
PAPER_LOAD_N = 0.05 * 9.81
#: Sec. IV-B: transverse tip deflection at q_2 = 0 under 50 g, in the bending plane (m).
CASE1_DEFLECTION_IN_PLANE = 3.72e-3
#: Sec. IV-B: the same out of the bending plane (m).
CASE1_DEFLECTION_OUT_OF_PLANE = 1.36e-3
#: Table VI (max, min, mean computation time, s), MATLAB fmincon + ode45.
CASE1_TIMES_S = {'unloaded': (0.859, 0.3594, 0.586), 'tip load in plane': (3.469, 2.094, 2.537),
                 'mid load in plane': (7.469, 2.594, 4.527),
                 'tip load out of plane': (7.266, 4.125, 5.734)}
#: Table IX.
CASE2_TIMES_S = {'unloaded': (5.125, 0.234, 3.526), 'tip load in plane': (5.687, 3.531, 4.273)}
#: Sec. IV-F: max, min, mean for the three-tube grid.
CASE3_TIMES_S = {'unloaded grid': (47.74, 0.687, 18.605)}

# Case 1 values (Table IV) at the Case 1 backbone angle phi = 90 deg, the reference of the
# backbone-arc scaling used for Case 2 (SI: N m^2 and m).
_CASE1_REFERENCE = (
    {'EI_x': 17.83e-4, 'EI_y': 1.25e-4, 'GJ': 1.08e-4, 'offset': -1.09e-3},
    {'EI_x': 20.70e-4, 'EI_y': 1.85e-4, 'GJ': 1.71e-4, 'offset': 0.94e-3},
)
#: Eq. (40) for Case 2: phi_o = 80 deg at the pattern start, phi_f = 120 deg at the tip.
CASE2_TAPER_DEG = (80.0, 120.0)
#: Table VII patterned lengths (m) and the length L of the bending section.
CASE2_PATTERN_LENGTHS = (0.030, 0.035)


def case2_profiles(samples: int = 9) -> list[dict]:
    """Derive the Case 2 tube profiles (polynomials in s_i, SI) written in case2.yaml.

    1. Sweep the backbone angle over [80, 120] deg (``samples`` points, like an FEA sweep) with
       :func:`backbone_arc_sweep` scaled to Case 1's measured values at 90 deg.
    2. Fit rigidities with quadratics and offsets with lines in phi (sec. IV-C).
    3. Compose with the taper of eq. (40) over each tube's pattern, s_i in [L - L_i, L].
    Returns, per tube, {'EI_x', 'EI_y', 'GJ', 'offset': coefficients, 'r2': {key: R^2}}.
    """
    phi_o, phi_f = (math.radians(a) for a in CASE2_TAPER_DEG)
    angles = np.linspace(phi_o, phi_f, samples)
    length = CASE2_PATTERN_LENGTHS[0]
    out = []
    for reference, pattern in zip(_CASE1_REFERENCE, CASE2_PATTERN_LENGTHS):
        sweep = backbone_arc_sweep(reference, math.radians(90.0), angles)
        tube = {'r2': {}}
        for key, degree in (('EI_x', 2), ('EI_y', 2), ('GJ', 2), ('offset', 1)):
            coeffs, r2 = fit_backbone_sweep(angles, sweep[key], degree)
            tube[key] = taper_profile(coeffs, phi_o, phi_f, length - pattern, pattern)
            tube['r2'][key] = r2
        out.append(tube)
    return out
