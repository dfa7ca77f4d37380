# Violent sway sloshing (docs/method.md §12.5, Figs. 21–23): tank L = 0.6 m × h = 0.3 m (closed), water
# d = 0.12 m, X_s = a0(1 − cos ωt) with a0 = 0.05 m and T = 1.5 s (ω/ω1 = 0.783), 10 forcing periods
# (the case's `periods`; t~ = t·sqrt(g/d), T~ = 13.562, so t~_end = 135.62), in the tank frame.
# Probes: left-wall pressure at 0.1 m and 0.05 m (p/(ρ0 g d)), each twice: from the wall particles
# (`p_left_100mm`, as in the dam break) and from the fluid at the wall (`p_left_100mm_fluid`, a Shepard
# average; WCSPH's dry wall particles keep stale densities, docs/experiments.md), and the left-wall
# run-up; free-surface and pressure snapshots over the ninth period. Summary per pressure column: peak
# pressure, impacts, impact period (in forcing periods), mean impact peak and mean impact hump (impacts are
# found in a moving average over 0.05 T, `impact_smoothing`; docs/experiments.md).
# Cost: long. WCSPH at its paper step (dt~ 0.000313, 433 302 steps), measured 2026-12-14 at one thread
# per job: 707 s at M = 2880, 967 s at 4500, 1714 s at 6480 (docs/experiments.md); at M = 2880 on
# 2026-12-18 beside a second job, 819 s wall (723 CPU s). ISPH and CISPH2 (dt~ 0.008, 16 953 steps) took
# 684 and 707 CPU s at M = 2880, the second solve of α included. Run on a cluster or pick the particle
# counts with a method entry's `axes`.
name: sloshing_violent
description: violent sway sloshing, a0 = 0.05 m, T = 1.5 s, 10 periods, WCSPH/ISPH/CISPH2 × M = 2880…8820
case:
  name: sloshing_violent
# ISPH and CISPH2 with the paper's α = 0.1 (`initial_sum`, `position`), the water-level wall rules and the
# particle-scale gradient term of the small sloshing, and p = 0 on walls that only spray touches
# (`spray_walls_zero`); none of the last three is in the paper. All three projection methods at dt~ = 0.008
# (§12.5; the paper's ISPH/CISPH2 step elsewhere is 0.002, 4× the cost). Without the density term (α = 0)
# the fluid in the bottom-left corner lifts off the bed after one period and CISPH2 leaves the tank at
# t~ = 14.9; with α = 0.1 but without the spray rule it lasts to t~ = 52.2 (ISPH 18.1), both ending on a
# solve that does not converge; ISPH with rtol 1e-8 goes on to t~ = 38.5, where one spray particle beside
# the wall gives its wall particles 1e6 ρgL. With all of it ISPH and CISPH2 run the 10 periods at
# M = 2880 (ISPH also at 4500); CISPH2 at M = 4500 leaves the tank at t~ = 12.9, and at dt~ = 0.002 (M = 2880) at 65.7
# (docs/experiments.md, "α = 0.1 with the gradient term"). ISPH_R also gets `wall_min_normal_moment: 0.1`
# (not in the paper): a wall particle that sees its wall and only a few fluid particles far off it gets
# p = 0 instead of an ill-conditioned Neumann row. Without it ISPH_R leaves at t~ = 18.9; with it at
# t~ = 45.8, from a pressure spike inside the fluid (docs/experiments.md, "A wall row that sees almost no
# fluid").
methods:
  - {name: wcsph, axes: {dt: [0.000313]}}
  - {name: isph, params: {alpha: 0.1, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, gradient_stabilisation: 1.0, spray_walls_zero: true}}
  - {name: cisph2, params: {alpha: 0.1, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, gradient_stabilisation: 1.0, spray_walls_zero: true}}
  - {name: isph_r, params: {alpha: 0.0, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, stabilisation: 2.0, spray_walls_zero: true, wall_min_normal_moment: 0.1}}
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
