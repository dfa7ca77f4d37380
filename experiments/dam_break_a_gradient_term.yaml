# Dam break A with and without the particle-scale gradient term (`gradient_stabilisation`, β = 0 / 1),
# ISPH, CISPH1, CISPH2 with α = 0 as in dam_break_a.yaml, M = 800 … 7200, to t~ = 3. The term makes the
# correction gradient the adjoint of the divergence (4b) on particle-scale pressures and removes the
# step's own growing mode at the column's top corner (growth factor per step on small velocities, frozen
# particles: CISPH2 1.0175 → 0.99997, ISPH 1.0240 → 0.99997 at M = 800; docs/experiments.md, "The step's
# own growth factor"). Front error against Martin & Moyce and p1 roughness in the summary.
#   isphr-batch run experiments/dam_break_a_gradient_term.yaml --jobs 2
name: dam_break_a_gradient_term
description: dam break A, ISPH/CISPH1/CISPH2 × gradient_stabilisation 0/1 × M = 800…7200, to t~ = 3
case:
  name: dam_break
methods:
  - {name: isph, params: {alpha: 0.0}}
  - {name: cisph1, params: {alpha: 0.0}}
  - {name: cisph2, params: {alpha: 0.0}}
axes:
  particles: [800, 1800, 3200, 7200]
  gradient_stabilisation: [0.0, 1.0]
t_end: 3.0
outputs:
  interval: 0.002
figures:
  - {kind: convergence, metric: front_error_martin_moyce, filter: {gradient_stabilisation: 1.0}, name: front_error_with_term}
  - {kind: convergence, metric: p1_roughness, filter: {gradient_stabilisation: 1.0}, name: p1_roughness_with_term}
  - {kind: time_history, probe: p1, filter: {particles: 1800, method: cisph2}, group_by: gradient_stabilisation, name: p1_cisph2_m1800}
  - {kind: time_history, probe: x_front_over_l, filter: {particles: 1800}, name: front_m1800}
