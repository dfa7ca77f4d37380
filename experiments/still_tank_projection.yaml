# Still tank at rest for 2 s (t~ = 2·sqrt(g/d) = 8.86) with the projection methods, sweeping the §15 options
# that decide whether a hydrostatic state is kept: the α reference (Q13) and the correction gradient (Q4).
# docs/method.md §15 Q4 asks for exactly this test before the benchmarks.
name: still_tank_projection
case:
  name: still_water
  params: {particles: 800, h_over_s: 1.8}
methods: [isph, cisph1, cisph2]
axes:
  alpha_ref: [rho0, initial_sum, off_near_fs]
  pressure_gradient: [sph_symmetric, sph_difference, ma2007]
t_end: 8.86
outputs:
  interval: 0.05
