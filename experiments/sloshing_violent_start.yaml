# Violent sway sloshing (docs/method.md §12.5) at M = 2880 over the first half forcing period only, before any
# impact: the left-wall pressure at 0.1 m (`p_left_100mm_fluid_peak`) with the keys of
# experiments/sloshing_violent.yaml, and ISPH also at α = 0. Measured 2026-12-22 (docs/experiments.md, "The
# violent tank with every method at every M"): ISPH with α = 0.1 reads 0.668 ρ0gd, twice what WCSPH (0.336),
# ISPH_R (0.329) and ISPH with α = 0 (0.336) read; CISPH2 with α = 0.1 reads 0.291. About 2 CPU minutes.
name: sloshing_violent_start
description: violent sway sloshing, M = 2880, the first half period, WCSPH / ISPH (α = 0, 0.1) / CISPH2 / ISPH_R
case:
  name: sloshing_violent
  params: {particles: 2880, periods: 0.5}
methods:
  - {name: wcsph, axes: {dt: [0.000313]}}
  - {name: isph, params: {pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, gradient_stabilisation: 1.0, spray_walls_zero: true}, axes: {alpha: [0.0, 0.1]}}
  - {name: cisph2, params: {alpha: 0.1, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, gradient_stabilisation: 1.0, spray_walls_zero: true, collision_distance: 1.0, wall_min_normal_moment: 0.1}, axes: {alpha: [0.1]}}
  - {name: isph_r, params: {alpha: 0.0, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, stabilisation: 2.0, spray_walls_zero: true, wall_min_normal_moment: 0.1, collision_distance: 1.0, fallback_isph_rows: true, shifting: lind2012}}
axes:
  dt: [0.008]
  alpha: [0.0]
outputs:
  interval: 0.01
figures:
  - {kind: time_history, probe: p_left_100mm_fluid, name: p100_fluid_first_half_period}
