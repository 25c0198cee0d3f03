"""The block size and tolerances of forward kinematics: when a row is ``ok``, and where the
compiled kernels hand over to the numpy reference (read by cdpr.forward.solve, the platform
solver and cdpr.compiled.forward)."""

# Poses are independent; blocks keep the (poses x cables) temporaries in cache, as in
# inverse_kinematics (docs/benchmarks.md has the timings of other block sizes).
CHUNK_POSES = 8_192
# A row is ``ok`` when its equilibrium holds to the coupled statics' contract: residual force
# below FORCE_TOLERANCE (1 + |W|) N, every cable closing to CLOSURE_TOLERANCE (1 + chord) m.
FORCE_TOLERANCE = 1e-9
CLOSURE_TOLERANCE = 1e-10
# Tension limits are met to this fraction of (1 + tau_max), as in the coupled statics.
LIMITS_RTOL = 1e-7
# Lengths beyond this many times the robot's size (1 + max |A_i|) are solved by the numpy
# reference even when the compiled kernels are on (cdpr.compiled.forward).
ABSURD_LENGTH = 1e6
# The sagging solve starts from the straight least-squares pose found to this fraction of the
# robot's size (a start: Newton's first step moves it by the sag anyway).
START_RTOL = 1e-6
