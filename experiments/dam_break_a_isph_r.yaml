# Dam break A (docs/method.md §12.1) with ISPH_R at the paper's dt~ = 0.008 (§11), M = 800, to t~ = 3.
# alpha: 0 as for the other projection methods in dam_break_a.yaml (α = 0.1 read literally diverges;
# with alpha_ref: initial_sum, ri_factor 0.5 completes with either density_correction: docs/experiments.md). The R_I study of Fig. 10 is the ri_factor axis; add particles
# (1250 … 7200) for the convergence study. Measured 2026-12-13 (M = 800): ri_factor 0.5 fails at
# t~ = 1.62 (front error 0.131 over the Martin & Moyce window), 0.7 at t~ = 1.94 (0.127), 0.9 at
# t~ = 1.18 (before the window ends); with pressure_gradient: sph_difference 0.7 completes (0.114).
name: dam_break_a_isph_r
description: dam break A, ISPH_R, M = 800, dt~ = 0.008, R_I factor 0.5/0.7/0.9, to t~ = 3
case:
  name: dam_break
methods:
  - {name: isph_r, params: {alpha: 0.0}}
axes:
  particles: [800]
  ri_factor: [0.5, 0.7, 0.9]
t_end: 3.0
outputs:
  interval: 0.008
  snapshots: [1.0, 2.0, 3.0]
figures:
  - {kind: time_history, probe: x_front_over_l}
  - {kind: time_history, probe: y_top_over_h}
  - {kind: time_history, probe: p1}
  - {kind: snapshot, time: 2.0}
