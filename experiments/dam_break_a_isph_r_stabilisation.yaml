# Dam break A (docs/method.md §12.1) with ISPH_R at the paper's dt~ = 0.008, to t~ = 3: M = 800 … 7200 ×
# R_I factor 0.5, 0.7, 0.9 (Figs. 9–10), with the MPS collision model at 1.0 s as in
# dam_break_a_isph_r_collision.yaml, × the row stabilisation θ = 0 (the paper's row), 2 (the dam break B
# and Table-1 setting) and 4. Neither the model nor θ is in the paper. Measured 2026-12-21, session 19
# (docs/experiments.md, "The row stabilisation in dam break A"): 9, 11 and 12 of the 12 jobs per θ reach
# t~ = 3.
name: dam_break_a_isph_r_stabilisation
description: dam break A, ISPH_R, α = 0.1 (initial_sum), collision model 1.0 s, M × R_I factor × θ, to t~ = 3
case:
  name: dam_break
methods:
  - {name: isph_r, params: {alpha: 0.1, alpha_ref: initial_sum, density_correction: velocity, collision_distance: 1.0}}
axes:
  particles: [800, 1800, 3200, 7200]
  ri_factor: [0.5, 0.7, 0.9]
  stabilisation: [0.0, 2.0, 4.0]
t_end: 3.0
outputs:
  interval: 0.008
  snapshots: [1.0, 2.0, 3.0]
figures:
  - {kind: time_history, probe: x_front_over_l, filter: {ri_factor: 0.5, stabilisation: 4.0}, name: fig9_front_by_m}
  - {kind: time_history, probe: y_top_over_h, filter: {ri_factor: 0.5, stabilisation: 4.0}, name: fig9_height_by_m}
  - {kind: time_history, probe: x_front_over_l, filter: {particles: 7200, stabilisation: 4.0}, group_by: ri_factor, name: fig10_front_by_ri_m7200}
  - {kind: time_history, probe: p1, filter: {particles: 800, stabilisation: 4.0}, group_by: ri_factor, name: fig10_p1_by_ri}
  - {kind: time_history, probe: p1, filter: {particles: 7200, stabilisation: 4.0}, group_by: ri_factor, name: fig10_p1_by_ri_m7200}
  - {kind: time_history, probe: p1, filter: {particles: 3200, ri_factor: 0.5}, group_by: stabilisation, name: p1_m3200_by_theta}
  - {kind: convergence, metric: front_error_martin_moyce, filter: {stabilisation: 4.0}, name: front_error_vs_s}
  - {kind: convergence, metric: p1_roughness, filter: {stabilisation: 4.0}, name: p1_roughness_vs_s}
  - {kind: snapshot, time: 2.0, filter: {ri_factor: 0.5, stabilisation: 4.0}}
