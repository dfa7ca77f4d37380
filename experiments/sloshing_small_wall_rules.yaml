# Small-amplitude sway sloshing, ISPH_R: which wall rule makes the wall column follow linear theory
# (docs/experiments.md, "The wall at the water level"). α = 0, `corrected`, `absent`, θ = 0, dt~ = 0.008,
# to t~ = 50; `wall_surface: above_fluid` × `fs_wall_directions` (all | neumann) × M. The earlier rule
# (`density`, `all`) is `sloshing_small_isph_r.yaml` as it was before 2026-12-14 (E_rη 7.5e-3 … 4.7e-3).
# Measured 2026-12-14 as separate sweeps of these 16 jobs (1 thread per job, 2 at a time): with `neumann`
# E_rη = 4.7e-4 … 2.7e-4 at M = 288 … 1800, the wall within 1.05× the quarter column, 1.9e-3 at 3200 and
# 1.4e-3 at 5000 (late growth), 7200 fails at t~ = 49.5; with `all` most M fail at t~ = 17–40.
# Cost: about 330 CPU s per census rule up to M = 1800, plus about 300 s (3200), 310 s (5000), 520 s (7200).
name: sloshing_small_wall_rules
description: sway sloshing, ISPH_R with wall_surface above_fluid, fs_wall_directions × M, θ = 0
case:
  name: sloshing_small
  params: {a0_over_d: 0.001, omega_ratio: 0.8, duration: 50.0}
methods:
  - {name: isph_r, params: {alpha: 0.0, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid}}
axes:
  particles: [288, 450, 800, 1250, 1800, 3200, 5000, 7200]
  fs_wall_directions: [all, neumann]
outputs:
  interval: 0.01
figures:
  - {kind: time_history, probe: eta_over_d, filter: {particles: 800}, group_by: fs_wall_directions, name: eta_m800_by_rule}
  - {kind: convergence, metric: e_r_eta, filter: {fs_wall_directions: neumann}, name: error_vs_s_neumann}
  - {kind: convergence, metric: e_r_eta_quarter, filter: {fs_wall_directions: neumann}, name: quarter_error_vs_s_neumann}
