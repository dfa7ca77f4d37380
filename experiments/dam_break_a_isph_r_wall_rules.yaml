# Dam break A (docs/method.md §12.1), ISPH_R as in dam_break_a_isph_r.yaml at R_I factor 0.5, across the
# sloshing's wall rules: `wall_surface` (density | above_fluid) × `fs_wall_directions` (all | neumann) ×
# θ (0 | 2) × M.
# Measured 2026-12-14 (2 jobs at a time, a few minutes in all): M = 800 completes with `density` (both
# census rules), M = 1800 with `density` + `neumann` only (front error 0.170, shifted 0.0117); every other
# job at θ = 0 leaves the tank at t~ = 0.93–2.26; with θ = 2 only M = 800 with above_fluid + all completes,
# the other 15 leave at t~ = 0.91–1.40
# (docs/experiments.md, "The wall at the water level").
name: dam_break_a_isph_r_wall_rules
description: dam break A, ISPH_R α = 0.1 (initial_sum, velocity), wall_surface × fs_wall_directions × θ × M
case:
  name: dam_break
methods:
  - {name: isph_r, params: {alpha: 0.1, alpha_ref: initial_sum, density_correction: velocity}}
axes:
  particles: [800, 1800, 3200, 7200]
  wall_surface: [density, above_fluid]
  fs_wall_directions: [all, neumann]
  stabilisation: [0.0, 2.0]
t_end: 3.0
outputs:
  interval: 0.008
figures:
  - {kind: time_history, probe: x_front_over_l, filter: {particles: [800, 1800]}, name: front_by_rule}
  - {kind: convergence, metric: front_error_martin_moyce_shifted, name: front_error_shifted_vs_s}
