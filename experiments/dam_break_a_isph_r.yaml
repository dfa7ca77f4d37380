# Dam break A (docs/method.md §12.1) with ISPH_R at the paper's dt~ = 0.008 (§11), to t~ = 3: the
# convergence over M (800 … 7200) and the R_I study of Fig. 10 (ri_factor 0.5, 0.7, 0.9), with the
# paper's α = 0.1 against each particle's initial kernel sum (alpha_ref: initial_sum) as one equation
# (density_correction: velocity), the set-up that runs M = 800 with ri_factor 0.5 (tests/isph_r.rs).
# Measured 2026-12-14: of the 12 jobs only that one reaches t~ = 3; the others fail at t~ = 0.84–1.86
# (docs/experiments.md). Metrics: front error against Martin & Moyce, unshifted and at its best time
# shift, the front speed down the tank, and the roughness of p1.
name: dam_break_a_isph_r
description: dam break A, ISPH_R, α = 0.1 (initial_sum), M = 800…7200 × R_I factor 0.5/0.7/0.9, to t~ = 3
case:
  name: dam_break
methods:
  - {name: isph_r, params: {alpha: 0.1, alpha_ref: initial_sum, density_correction: velocity}}
axes:
  particles: [800, 1800, 3200, 7200]
  ri_factor: [0.5, 0.7, 0.9]
t_end: 3.0
outputs:
  interval: 0.008
  snapshots: [1.0, 2.0, 3.0]
figures:
  - {kind: time_history, probe: x_front_over_l, filter: {ri_factor: 0.5}, name: fig9_front_by_m}
  - {kind: time_history, probe: y_top_over_h, filter: {ri_factor: 0.5}, name: fig9_height_by_m}
  - {kind: time_history, probe: x_front_over_l, filter: {particles: 800}, group_by: ri_factor, name: fig10_front_by_ri}
  - {kind: time_history, probe: p1, filter: {particles: 800}, group_by: ri_factor, name: fig10_p1_by_ri}
  - {kind: convergence, metric: front_error_martin_moyce, name: front_error_vs_s}
  - {kind: convergence, metric: front_error_martin_moyce_shifted, name: front_error_shifted_vs_s}
  - {kind: snapshot, time: 2.0, filter: {ri_factor: 0.5}}
