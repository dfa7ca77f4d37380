# Small-amplitude sway sloshing (docs/method.md §12.4) with ISPH_R in the configuration that runs it to
# t~ = 50 (measured 2026-12-14, docs/experiments.md, "The wall at the water level"): α = 0, the corrected
# difference gradient (`pressure_gradient: corrected`), the wet wall particles with no fluid above them at
# p = 0 (`wall_surface: above_fluid`) and out of every row (`surface_walls: absent`), and out of the
# free-surface census (`fs_wall_directions: neumann`), and the particle-scale stabilisation θ = 2, none of
# it in the paper. With the defaults ISPH_R and CISPH2 leave the tank (the still tank's contact-line climb).
# The paper's ISPH_R time step, dt~ = 0.008. 1 thread per job: 6, 11, 19, 29, 43, 82 s CPU at
# M = 288 … 3200 (E_rη 2.9e-4 … 1.4e-4 … 2.9e-4; measured 2026-12-25).
# This is sloshing_small.yaml's ISPH_R before it took particle shifting: the comparison for it
# (docs/experiments.md, "ISPH_R's break-up in the small sloshing"; with shifting 1.8e-4 … 1.2e-4).
name: sloshing_small_isph_r
description: sway sloshing, ISPH_R (corrected gradient, walls at the water level at p = 0 and out of rows and census, θ = 2, no shifting), M = 288…3200
case:
  name: sloshing_small
  params: {a0_over_d: 0.001, omega_ratio: 0.8, duration: 50.0}
methods:
  - {name: isph_r, params: {alpha: 0.0, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, stabilisation: 2.0}}
axes:
  particles: [288, 450, 800, 1250, 1800, 3200]
outputs:
  interval: 0.01
figures:
  - {kind: time_history, probe: eta_over_d, filter: {particles: [288, 800, 3200]}, name: fig17_eta_isph_r}
  - {kind: convergence, metric: e_r_eta, name: fig19_error_vs_s}
  - {kind: convergence, metric: e_r_eta_quarter, name: quarter_error_vs_s}
  - {kind: error_vs_cpu, metric: e_r_eta, name: fig20_error_vs_cpu}
  - kind: level_crossing
    metric: e_r_eta
    log10_level: -3.4
    x: s
    reference: {isph_r: -1.62}
    reference_label: "Zheng, Ma & Duan (2014) Fig. 19"
    name: headline_s_at_log_e_-3.4
