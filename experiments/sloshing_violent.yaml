# Violent sway sloshing (docs/method.md §12.5, Figs. 21–23): tank L = 0.6 m × h = 0.3 m (closed), water
# d = 0.12 m, X_s = a0(1 − cos ωt) with a0 = 0.05 m and T = 1.5 s (ω/ω1 = 0.783), 10 forcing periods
# (the case's `periods`; t~ = t·sqrt(g/d), T~ = 13.562, so t~_end = 135.62), in the tank frame.
# Probes: left-wall pressure at 0.1 m and 0.05 m (p/(ρ0 g d)), each twice: from the wall particles
# (`p_left_100mm`, as in the dam break) and from the fluid at the wall (`p_left_100mm_fluid`, a Shepard
# average; WCSPH's dry wall particles keep stale densities, docs/experiments.md), and the left-wall
# run-up; free-surface and pressure snapshots over the ninth period. Summary per pressure column: peak
# pressure, impacts, impact period (in forcing periods), mean impact peak and mean impact hump (impacts are
# found in a moving average over 0.05 T, `impact_smoothing`; docs/experiments.md).
# Cost: long. CPU s per job, one thread, measured 2026-12-22 (session 24) on this 2-core machine, two jobs at a
# time: see docs/experiments.md, "The violent tank with every method at every M". Run it on a cluster
# (`isphr-batch slurm`) or pick the particle counts with a method entry's `axes`.
name: sloshing_violent
description: violent sway sloshing, a0 = 0.05 m, T = 1.5 s, 10 periods, WCSPH/ISPH/CISPH2/ISPH_R × M = 2880…8820
case:
  name: sloshing_violent
# Each method with the one setting of this project that runs the 10 periods at every M (session 24). Beyond
# the paper (README, "The keys beyond the paper"):
# - ISPH and CISPH2: the paper's α = 0.1 (`initial_sum`, `position`), the water-level wall rules [A], the
#   particle-scale gradient term [B] and p = 0 on walls that only spray touches [spray]. Without the
#   density term (α = 0) the fluid in the bottom-left corner lifts off the bed after one period.
# - CISPH2 also: the MPS collision model at 1.0 s [C] and `wall_min_normal_moment: 0.1` [W] (a wall particle
#   that sees its wall and only a few fluid particles gets p = 0 instead of an ill-conditioned Neumann row).
#   Without [W] it leaves the tank at M = 4500 (t~ 18.03); without either, at every M (2880 at 9.24 periods,
#   the others within 4).
# - ISPH_R: α = 0, [A], θ = 2, [spray], [W], [C], `fallback_isph_rows` [F] (a step whose Rankine system
#   does not solve is solved with ISPH's rows; the summary's `row_fallback_steps` counts them) and Lind et
#   al.'s particle shifting [S]. Without [S] it fails at M = 6480 and 8820 (6.0 and 6.8 periods); without
#   [C, F], within the first 2.1 periods at every M.
# docs/experiments.md has each of these measured ("α = 0.1 with the gradient term", "A wall row that sees
# almost no fluid", "A collision model for ISPH_R", "ISPH's rows where ISPH_R's do not solve", "CISPH2 in
# the violent tank with the wall-moment rule", "ISPH_R in the violent tank with shifting").
methods:
  - {name: wcsph, axes: {dt: [0.000313]}}
  - {name: isph, params: {alpha: 0.1, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, gradient_stabilisation: 1.0, spray_walls_zero: true}}
  - {name: cisph2, params: {alpha: 0.1, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, gradient_stabilisation: 1.0, spray_walls_zero: true, collision_distance: 1.0, wall_min_normal_moment: 0.1}}
  - {name: isph_r, params: {alpha: 0.0, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, stabilisation: 2.0, spray_walls_zero: true, wall_min_normal_moment: 0.1, collision_distance: 1.0, fallback_isph_rows: true, shifting: lind2012}}
axes:
  particles: [2880, 4500, 6480, 8820]
  dt: [0.008]
outputs:
  interval: 0.01
  snapshots: [108.5, 111.89, 115.28, 118.67, 122.06]   # t/T = 8, 8.25, 8.5, 8.75, 9
figures:
  # Fig. 21: free-surface profiles at M = 2880, 4500, 8820 (particles coloured by pressure) and probe histories
  - {kind: snapshot, time: 111.89, filter: {particles: [2880, 4500, 8820]}, name: fig21a_t8.25T}
  - {kind: snapshot, time: 115.28, filter: {particles: [2880, 4500, 8820]}, name: fig21a_t8.5T}
  - {kind: time_history, probe: p_left_100mm, filter: {method: cisph2}, name: fig21b_p100_cisph2_by_m}
  - {kind: time_history, probe: p_left_100mm_fluid, filter: {method: wcsph}, name: fig21b_p100_fluid_wcsph_by_m}
  - {kind: time_history, probe: p_left_50mm, filter: {method: cisph2}, name: fig21b_p50_cisph2_by_m}
  # Fig. 22: pressure fields, CISPH2 against ISPH_R at M = 8820
  - {kind: snapshot, time: 115.28, filter: {particles: 8820, method: [cisph2, isph_r]}, name: fig22_pressure_m8820}
  # Fig. 23: the sensor at 0.1 m for the methods (no experimental record is in data/reference)
  - {kind: time_history, probe: p_left_100mm, filter: {particles: 8820}, name: fig23_p100_m8820}
  - {kind: time_history, probe: p_left_100mm_fluid, filter: {particles: 8820}, name: fig23_p100_fluid_m8820}
  - {kind: time_history, probe: p_left_50mm, filter: {particles: 8820}, name: fig23_p50_m8820}
  - {kind: time_history, probe: runup_left_over_d, filter: {particles: 8820}, name: runup_m8820}
  # the same at the coarsest M, where the runs of docs/experiments.md were made
  - {kind: time_history, probe: p_left_100mm, filter: {particles: 2880}, name: fig23_p100_m2880}
  - {kind: time_history, probe: p_left_100mm_fluid, filter: {particles: 2880}, name: fig23_p100_fluid_m2880}
  # the same with the y axis cut to the ordinary impacts (CISPH2's one 78 ρ0gd sample sets the range above)
  - {kind: time_history, probe: p_left_100mm_fluid, filter: {particles: 2880}, y_range: [-1.0, 4.0], name: fig23_p100_fluid_m2880_zoom}
  - {kind: time_history, probe: p_left_100mm_fluid, filter: {particles: 8820}, y_range: [-1.0, 4.0], name: fig23_p100_fluid_m8820_zoom}
  - {kind: metric_vs_parameter, metric: p_left_100mm_impact_period, x: particles, log_y: false, name: impact_period_vs_m}
  - {kind: metric_vs_parameter, metric: p_left_100mm_impact_peak_mean, x: particles, log_y: false, name: impact_peak_vs_m}
  - {kind: metric_vs_parameter, metric: p_left_100mm_fluid_impact_peak_mean, x: particles, log_y: false, name: impact_peak_fluid_vs_m}
  - {kind: metric_vs_parameter, metric: p_left_100mm_fluid_impact_hump_mean, x: particles, log_y: false, name: impact_hump_fluid_vs_m}
