# Small-amplitude sway sloshing (docs/method.md §12.4), ISPH_R with the keys of sloshing_small_isph_r.yaml
# (sloshing_small.yaml's before it took particle shifting) plus the
# MPS particle collision model at 1.0 s (not in the paper): what the model costs in gentle flow
# (docs/experiments.md, "A collision model for ISPH_R"). Measured 2026-12-20: every M finishes, E_rη
# 1.14e-3 / 6.43e-4 / 4.70e-4 / 3.71e-4 at M = 800 / 3200 / 5000 / 7200, against 1.75e-4 / 2.86e-4 /
# 4.91e-4 / failed at t~ = 45 without it. About 700 CPU s, one thread per job.
name: sloshing_small_isph_r_collision
description: sway sloshing, ISPH_R as in sloshing_small_isph_r.yaml with the collision model at 1.0 s, M = 800…7200
case:
  name: sloshing_small
  params: {a0_over_d: 0.001, omega_ratio: 0.8, duration: 50.0}
methods:
  - {name: isph_r, params: {alpha: 0.0, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, stabilisation: 2.0, collision_distance: 1.0}}
axes:
  particles: [7200, 5000, 3200, 800]
outputs:
  interval: 0.01
figures:
  - {kind: time_history, probe: eta_over_d, name: fig17_eta_isph_r_collision}
  - {kind: convergence, metric: e_r_eta, name: fig19_error_vs_s}
