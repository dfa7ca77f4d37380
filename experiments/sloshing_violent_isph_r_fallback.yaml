# Violent sway sloshing (docs/method.md §12.5), as experiments/sloshing_violent.yaml, for ISPH_R only, with
# two additions that are not in the paper (docs/experiments.md, "ISPH's rows where ISPH_R's do not solve"):
# the MPS particle collision model at 1.0 s (`collision_distance`, e = 0.2), and `fallback_isph_rows`: a
# step whose pressure system does not solve (BiCGSTAB and the LU fallback both fail) is solved once more
# with ISPH's rows (20a) for the inner fluid particles. The summary's `row_fallback_steps` counts those
# steps. With the model alone, ISPH_R's runs at these M end on a pressure solve between t~ = 25 and 53.
# Measured 2026-12-21, one thread per job, wall time beside other work: M = 2880 10 periods (169 fallback
# steps; 957 CPU s in session 16), 4500 10 periods (95; 1309 s), 6480 fails at t~ 80.91 (79; 1158 s),
# 8820 fails at t~ 91.73 (248; 1413 s): a particle out of the tank after steps on end on ISPH's rows.
name: sloshing_violent_isph_r_fallback
description: violent sway sloshing, 10 periods, ISPH_R with the collision model at 1.0 s and ISPH's rows where its own do not solve × M = 2880…8820
case:
  name: sloshing_violent
methods:
  - {name: isph_r, params: {alpha: 0.0, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, stabilisation: 2.0, spray_walls_zero: true, wall_min_normal_moment: 0.1, collision_distance: 1.0, fallback_isph_rows: true}}
axes:
  particles: [2880, 4500, 6480, 8820]
  dt: [0.008]
outputs:
  interval: 0.01
  snapshots: [108.5, 111.89, 115.28, 118.67, 122.06]   # t/T = 8, 8.25, 8.5, 8.75, 9
figures:
  - {kind: snapshot, time: 115.28, name: fig21a_t8.5T}
  - {kind: snapshot, time: 115.28, filter: {particles: 8820}, name: fig22_pressure_m8820}
  - {kind: time_history, probe: p_left_100mm, name: fig23_p100_by_m}
  - {kind: time_history, probe: p_left_100mm_fluid, name: fig23_p100_fluid_by_m}
  - {kind: time_history, probe: p_left_100mm_fluid, y_range: [-1.0, 4.0], name: fig23_p100_fluid_by_m_zoom}
  - {kind: time_history, probe: p_left_50mm, name: fig23_p50_by_m}
  - {kind: metric_vs_parameter, metric: p_left_100mm_impact_period, x: particles, log_y: false, name: impact_period_vs_m}
  - {kind: metric_vs_parameter, metric: p_left_100mm_impact_peak_mean, x: particles, log_y: false, name: impact_peak_vs_m}
