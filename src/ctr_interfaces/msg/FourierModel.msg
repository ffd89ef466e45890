# A Fourier-series kinematic model of a concentric tube robot (seed 002, eqs 1-3).
#
# Each output coordinate y_j (tip position x, y, z in m; tip direction, the z axis of
# the tip frame, unit vector) is linear in its coefficients: y_j = c_j^T phi(q), where
# phi is the tensor product, over the model variables, of the truncated Fourier basis
# [1, cos(k w q), sin(k w q)] for k = 1..order, w = 2 pi / wavelength.

std_msgs/Header header

# Monotonically increasing: every new estimate (offline fit or RLS update) gets a larger one.
uint64 version

# Truncation order q of the Fourier series (the same for every variable).
uint32 order

# Names of the model variables, in the order of phi's tensor product
# (e.g. ["alpha_2", "alpha_3", "l_3"]).
string[] variable_names

# Wavelength per variable, in the variable's unit (rad for rotations, m for extensions).
float64[] wavelengths

# Names of the output coordinates (e.g. ["x", "y", "z", "dx", "dy", "dz"]).
string[] output_names

# Number of coefficients per output coordinate ((2 order + 1)^len(variable_names)).
uint32 coefficients_per_output

# Coefficients, row-major: output_names.size() rows of coefficients_per_output values.
float64[] coefficients

# Where the coefficients came from: "offline_fit" or "rls".
string source
