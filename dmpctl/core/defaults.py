"""Default parameters that light modules (the CLI's option help) need without numpy."""

#: Neighbouring kernels cross at this fraction of their peak by default. With global
#: least squares wide overlap fits far better than the usual 0.5: on the 12 benchmark demos
#: (bench/demos.py, 50 kernels) the median reproduction RMSE was 1.9e-4 of the extent at
#: 0.5, 1.8e-5 at 0.7, 3.9e-6 at 0.8 and 4.1e-6 at 0.9, with the same error after a goal
#: change; past 0.8 the weights grow (ill-conditioning) for no gain.
DEFAULT_OVERLAP = 0.8

#: Stiffness K of ``tau dv/dt = K (g - x) - D v + ...`` for every kind (with the default
#: D = 2 sqrt(K) = 25 the system is critically damped).
DEFAULT_K = 156.25
#: Ridge factor of the weights' least squares on column-normalized regressors.
DEFAULT_RIDGE = 1e-9
