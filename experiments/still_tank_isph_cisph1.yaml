# Issue #5's still tank (2 s at rest: largest displacement < 0.1 s, bottom pressure within 2 %) for ISPH
# and CISPH1 with every addition that helps CISPH2 hold it: the water-level wall rules [A] and the
# particle-scale gradient term [B] (README), over the wall layout (§8.1) and the dummy rows
# (`dummy_rows: extrapolated`: the operators see a full support at the walls). t~ = 2·sqrt(g/d) = 8.86 at
# dt~ = 0.002, M = 800. docs/experiments.md, "ISPH and CISPH1 on the still tank: every option" gives the
# results, and the variations run beside it (α = 0.1, shifting, dt~, M = 3200). Cost: 8 jobs, about 70 s on
# 2 cores.
name: still_tank_isph_cisph1
description: still tank for 2 s, ISPH and CISPH1 with [A, B], wall layout × dummy rows
case:
  name: still_water
  params: {particles: 800, h_over_s: 1.8}
methods:
  - {name: isph, params: {alpha: 0.0, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, gradient_stabilisation: 1.0}}
  - {name: cisph1, params: {alpha: 0.0, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, gradient_stabilisation: 1.0}}
axes:
  dummy_rows: [none, extrapolated]
  wall_offset: [on_wall, lattice]
  dt: [0.002]
t_end: 8.86
outputs:
  interval: 0.05
figures:
  - {kind: time_history, probe: max_displacement_over_s, name: displacement}
