# Violent sway sloshing (docs/method.md §12.5), CISPH2 with the keys of
# experiments/sloshing_violent_cisph2_collision.yaml (collision model at 1.0 s) plus
# `wall_min_normal_moment: 0.1` ([W]; not in the paper), the rule ISPH_R's violent runs use: a wet wall
# particle whose Ma stencil sees its wall and only a few fluid particles far off it (S_nn / S_tt < 0.1)
# takes p = 0 instead of a Neumann row. Without it CISPH2 at M = 4500 leaves the tank at t~ = 18.03
# through the roof: at step 2245 the wall particles under the jet climbing the right wall (ρ*/ρ0 0.77-0.92)
# get Neumann rows that give them p = -101 and -163 ρgL, which throws the jet up at 27 m/s
# (docs/experiments.md, "CISPH2 in the violent tank with the wall-moment rule"). With it all four run the
# 10 periods. Cost, one thread per job: 582, 1111, 1852 and 2796 CPU s at M = 2880, 4500, 6480, 8820
# (2026-12-22).
name: sloshing_violent_cisph2_wall_moment
description: violent sway sloshing, 10 periods, CISPH2 with the collision model and the wall-moment rule × M = 2880…8820
case:
  name: sloshing_violent
methods:
  - {name: cisph2, params: {alpha: 0.1, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, gradient_stabilisation: 1.0, spray_walls_zero: true, collision_distance: 1.0, wall_min_normal_moment: 0.1}}
axes:
  particles: [2880, 4500, 6480, 8820]
  dt: [0.008]
outputs:
  interval: 0.01
  snapshots: [108.5, 111.89, 115.28, 118.67, 122.06]   # t/T = 8, 8.25, 8.5, 8.75, 9
figures:
  - {kind: snapshot, time: 115.28, name: fig21a_t8.5T}
  - {kind: time_history, probe: p_left_100mm, name: fig23_p100_by_m}
  - {kind: time_history, probe: p_left_100mm_fluid, name: fig23_p100_fluid_by_m}
  - {kind: time_history, probe: p_left_100mm_fluid, y_range: [-1.0, 4.0], name: fig23_p100_fluid_by_m_zoom}
  - {kind: time_history, probe: p_left_50mm, name: fig23_p50_by_m}
  - {kind: metric_vs_parameter, metric: p_left_100mm_fluid_impact_period, x: particles, log_y: false, name: impact_period_fluid_vs_m}
  - {kind: metric_vs_parameter, metric: p_left_100mm_fluid_impact_hump_mean, x: particles, log_y: false, name: impact_hump_fluid_vs_m}
