# WCSPH still water, 1 m × 0.5 m, for 2 s (t~ = 2/sqrt(0.5/9.81) = 8.86): the hydrostatic
# regression of issue 2, over the smoothing length (pairing instability of the cubic spline
# at h/s ≥ 1.5) and the wall layout (on the walls or half a spacing outside).
name: still_water_wcsph
case:
  name: still_water
  params: {particles: 800}
methods: [{name: wcsph, dt: 0.001}]
axes:
  h_over_s: [1.3, 1.5, 1.8]
  wall_offset: [lattice, on_wall]
t_end: 8.86
outputs:
  interval: 0.1
