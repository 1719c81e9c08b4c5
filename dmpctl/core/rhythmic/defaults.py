"""Constants and default parameters of the rhythmic kind (numpy-free: option help reads them)."""

import math

TWO_PI = 2.0 * math.pi
#: Default number of kernels per period.
DEFAULT_KERNELS = 50
#: Default height at which neighbouring kernels cross. Wider than the discrete default:
#: the limit cycle is fitted in position space, where smooth overlapping kernels
#: reproduce smooth cycles far better (wiping demo, 50 kernels: RMSE 2.6e-5 m at 0.5,
#: 5e-7 m at 0.8) while the weights stay close to the forcing term's values.
DEFAULT_RHYTHMIC_OVERLAP = 0.8
#: The period estimate needs a repetition at least this similar (normalized autocorrelation).
MIN_CORRELATION = 0.5
#: And at least this many cycles in the demonstration.
MIN_CYCLES = 2.0
REGRESSIONS = ("ridge", "lwr")
