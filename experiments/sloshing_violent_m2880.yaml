# Violent sway sloshing (docs/method.md §12.5) at M = 2880, one complete set for Figs. 21–23: SPH (WCSPH),
# ISPH, CISPH2 and ISPH_R with the keys of experiments/sloshing_violent.yaml (its comments say which are not
# in the paper and why), each run the 10 periods. The jobs are that file's jobs at M = 2880, with the same
# ids. CPU s, one thread per job, two jobs at a time on two cores (session 24, 2026-12-22): WCSPH 538,
# ISPH 605, CISPH2 582, ISPH_R 410.
name: sloshing_violent_m2880
description: violent sway sloshing at M = 2880, 10 periods, WCSPH / ISPH / CISPH2 / ISPH_R, one complete set for Figs. 21–23
case:
  name: sloshing_violent
  params: {particles: 2880}
methods:
  - {name: wcsph, axes: {dt: [0.000313]}}
  - {name: isph, params: {alpha: 0.1, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, gradient_stabilisation: 1.0, spray_walls_zero: true}}
  - {name: cisph2, params: {alpha: 0.1, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, gradient_stabilisation: 1.0, spray_walls_zero: true, collision_distance: 1.0, wall_min_normal_moment: 0.1}}
  - {name: isph_r, params: {alpha: 0.0, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, stabilisation: 2.0, spray_walls_zero: true, wall_min_normal_moment: 0.1, collision_distance: 1.0, fallback_isph_rows: true, shifting: lind2012}}
axes:
  dt: [0.008]
outputs:
  interval: 0.01
  snapshots: [108.5, 111.89, 115.28, 118.67, 122.06]   # t/T = 8, 8.25, 8.5, 8.75, 9
figures:
  # Fig. 21: free-surface profiles, particles coloured by pressure
  - {kind: snapshot, time: 111.89, name: fig21_t8.25T}
  - {kind: snapshot, time: 115.28, name: fig21_t8.5T}
  # Fig. 22: pressure fields, CISPH2 against ISPH_R
  - {kind: snapshot, time: 115.28, filter: {method: [cisph2, isph_r]}, name: fig22_pressure}
  # Fig. 23: the sensors for the methods (no experimental record is in data/reference)
  - {kind: time_history, probe: p_left_100mm, name: fig23_p100}
  - {kind: time_history, probe: p_left_100mm_fluid, name: fig23_p100_fluid}
  - {kind: time_history, probe: p_left_100mm_fluid, y_range: [-1.0, 4.0], name: fig23_p100_fluid_zoom}
  - {kind: time_history, probe: p_left_50mm, name: fig23_p50}
  - {kind: time_history, probe: p_left_50mm, y_range: [-1.0, 6.0], name: fig23_p50_zoom}
  - {kind: time_history, probe: runup_left_over_d, name: runup}
