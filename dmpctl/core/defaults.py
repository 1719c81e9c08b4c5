"""Default parameters that light modules (the CLI's option help) need without numpy."""

import math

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

#: Default phase constant of the kernels, ``s(tau) = exp(-alpha)``, and the default gate
#: of the forcing term (dmpctl.core.gating), chosen together by bench/bench_fidelity.py
#: (bench/results.md, "Fidelity"). The ungated form of mapping version 1 (p = q = s)
#: needed alpha = 15 for the forcing and Pastor terms to have died out by tau (its
#: primitives store their own alpha); with gates that reach 0 at tau the phase only places
#: the kernels, and a slow one fits better. linear_fast: the Pastor signal decays fastest,
#: so a new goal is reached soonest; linear_tail: the same with tail signals, which follow
#: the deceleration into the goal (mapping version 3).
DEFAULT_ALPHA = 2.0
DEFAULT_GATE = "linear_tail"

#: Default stiffness (D = 2 sqrt(K) = 40), stiffer than the discrete default 156.25. It does
#: not change reproduction (the forcing term compensates), but the transformation system
#: settles e^-20 instead of e^-12.5 by the end of the movement, so after a new goal the
#: remaining error at t = tau is ~6e-6 instead of ~2e-4 per radian of goal change: a goal
#: orientation 180 degrees from the learned one is reached within 4e-5 rad, not 1.3e-3.
DEFAULT_CARTESIAN_K = 400.0

#: Default lambda of the dynamic potential field (units of length squared, for scenes about
#: one unit across; use ``lambda s^2`` at a scale s). Chosen with ``DEFAULT_BETA`` by
#: ``bench/bench_obstacles.py`` over a grid of (lambda, beta) on 60 scenes (2-D and 3-D
#: demos through obstacles of radius 0 to 0.15, on either side): the admissible point
#: (clearance >= 2% and goal error at 2 T <= 1e-3 of the extent on every scene) with the
#: most clearance per unit of path deviation. There: worst clearance 4.8% of the extent,
#: median path deviation 15.5%; see bench/results.md, "Obstacle avoidance".
DEFAULT_LAM = 1.0
#: Default beta of the dynamic potential field (see ``DEFAULT_LAM``). Above 1 the field is
#: continuous where the motion stops approaching an obstacle (theta = pi/2).
DEFAULT_BETA = 1.5

#: Defaults of the steering-angle method (Hoffmann et al. 2009).
DEFAULT_GAMMA = 1000.0
DEFAULT_STEER_BETA = 20.0 / math.pi

#: Scale-out: the largest number of files in one ``learn --each`` task, and of runs in one
#: summary-only ``generalize`` task (bench/results.md, "Scale-out"; dmpctl.parallel).
FILES_PER_TASK = 16
RUNS_PER_TASK = 16384
