# Dam break A with the paper's α = 0.1 (defaults `alpha_ref: initial_sum`, `density_correction: position`)
# and the particle-scale gradient term (`gradient_stabilisation: 1`, not in the paper), ISPH, CISPH1, CISPH2
# at M = 800, 1800, 3200, to t~ = 3; the α = 0 runs with and without the term are in
# dam_break_a_gradient_term.yaml. Measured 2026-12-18 (one job at a time, 9 jobs, 278 CPU s): ISPH
# completes every M (α = 0 with the term: fails at M = 3200); CISPH1 fails at M = 3200 (t~ 2.37) and
# CISPH2 at 1800 and 3200 (t~ 1.79, 1.77), each by a particle through the bottom
# (docs/experiments.md, "α = 0.1 with the gradient term").
#   isphr-batch run experiments/dam_break_a_alpha_gradient_term.yaml --jobs 2
name: dam_break_a_alpha_gradient_term
description: dam break A, ISPH/CISPH1/CISPH2 with α = 0.1 and gradient_stabilisation 1, M = 800…3200, to t~ = 3
case:
  name: dam_break
methods:
  - {name: isph, params: {alpha: 0.1, gradient_stabilisation: 1.0}}
  - {name: cisph1, params: {alpha: 0.1, gradient_stabilisation: 1.0}}
  - {name: cisph2, params: {alpha: 0.1, gradient_stabilisation: 1.0}}
axes:
  particles: [800, 1800, 3200]
t_end: 3.0
outputs:
  interval: 0.002
figures:
  - {kind: convergence, metric: front_error_martin_moyce, name: front_error}
  - {kind: convergence, metric: p1_roughness, name: p1_roughness}
  - {kind: time_history, probe: x_front_over_l, filter: {particles: 1800}, name: front_m1800}
