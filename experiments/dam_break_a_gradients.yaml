# Dam break A (docs/method.md §12.1), M = 800, α = 0: the projection methods' correction gradient
# (`pressure_gradient`, §15 Q4) against the wall layout (`wall_offset`, §8.1). Measured 2026-12-13
# (docs/experiments.md): front errors against Martin & Moyce, symmetric / difference form, ISPH
# 0.096 / 0.167 (on_wall), 0.111 / 0.162 (lattice); CISPH2 0.090 / 0.165 (on_wall), 0.110 / 0.157
# (lattice). With on_wall walls the symmetric form also drives the wall force that grows as H/s (the
# corner instability at M = 7200), which is why the default is the difference form.
name: dam_break_a_gradients
description: dam break A, M = 800, ISPH and CISPH2, correction gradient × wall layout
case:
  name: dam_break
  params: {particles: 800}
methods:
  - {name: isph, params: {alpha: 0.0}}
  - {name: cisph2, params: {alpha: 0.0}}
axes:
  wall_offset: [on_wall, lattice]
  pressure_gradient: [sph_symmetric, sph_difference]
t_end: 3.0
outputs:
  interval: 0.01
figures:
  - {kind: time_history, probe: x_front_over_l}
