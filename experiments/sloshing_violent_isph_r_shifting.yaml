# Violent sway sloshing (docs/method.md §12.5), ISPH_R with the keys of
# experiments/sloshing_violent_isph_r_fallback.yaml (which does not finish M = 6480, t~ 80.91, or 8820,
# 91.73) plus Lind et al.'s particle shifting (`shifting: lind2012`, Table 1's ISPH_R setting; not in the
# paper). Shifting keeps the particles nearer a lattice, which the Rankine rows'
# interpolation needs (docs/experiments.md, "ISPH_R in the violent tank with shifting").
name: sloshing_violent_isph_r_shifting
description: violent sway sloshing, 10 periods, ISPH_R with the collision model, ISPH's rows where its own do not solve, and particle shifting × M = 2880…8820
case:
  name: sloshing_violent
methods:
  - {name: isph_r, params: {alpha: 0.0, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, stabilisation: 2.0, spray_walls_zero: true, wall_min_normal_moment: 0.1, collision_distance: 1.0, fallback_isph_rows: true, shifting: lind2012}}
axes:
  particles: [2880, 4500, 6480, 8820]
  dt: [0.008]
outputs:
  interval: 0.01
  snapshots: [108.5, 111.89, 115.28, 118.67, 122.06]   # t/T = 8, 8.25, 8.5, 8.75, 9
figures:
  - {kind: snapshot, time: 115.28, name: fig21a_t8.5T}
  - {kind: snapshot, time: 115.28, filter: {particles: 8820}, name: fig22_pressure_m8820}
  - {kind: time_history, probe: p_left_100mm_fluid, name: fig23_p100_fluid_by_m}
  - {kind: time_history, probe: p_left_100mm_fluid, y_range: [-1.0, 4.0], name: fig23_p100_fluid_by_m_zoom}
  - {kind: time_history, probe: p_left_50mm, name: fig23_p50_by_m}
  - {kind: metric_vs_parameter, metric: p_left_100mm_fluid_impact_period, x: particles, log_y: false, name: impact_period_fluid_vs_m}
  - {kind: metric_vs_parameter, metric: p_left_100mm_fluid_impact_hump_mean, x: particles, log_y: false, name: impact_hump_fluid_vs_m}
