# Small-amplitude sway sloshing against linear theory (docs/method.md §12.4, §13, Figs. 17–20).
# Tank 1 m × 1 m (closed, 2d high) holding d = 0.5 m of water, swayed as X_s = a0(1 − cos ωt) with
# a0 = 0.001d and ω = 0.8ω1 (ω1 from the dispersion relation), computed in the tank frame, to
# t~ = t·sqrt(g/d) = 50 (the case's `duration`). Probe: η/d at the left wall with the analytic value
# beside it in the series; E_rη in the summary. Each method at its paper time step (§11): WCSPH
# dt~ = 0.000313, ISPH/CISPH2 0.002, ISPH_R 0.008. Walls: each method's preference (lattice for WCSPH,
# on_wall for the projection methods).
#
# Budget: measured 2026-12-25 (`--jobs 2`, 24 jobs, nothing else running): 17 min 7 s wall, 1843 CPU s
# summed over the jobs (docs/experiments.md, "ISPH_R's break-up in the small sloshing"). WCSPH above
# M = 3200 and ISPH / CISPH2 above M = 1800 are left to `sloshing_small_full.yaml` (this matrix at every M;
# `--out results/sloshing_small` then runs only the missing jobs): those eight jobs cost more than the
# whole of this file, 31 min 18 s wall and 3281 CPU s (2026-12-25, `--jobs 2`).
name: sloshing_small
description: sway sloshing, a0 = 0.001d, ω/ω1 = 0.8, to t~ = 50, WCSPH/ISPH/CISPH2/ISPH_R × M = 288…7200
case:
  name: sloshing_small
  params: {a0_over_d: 0.001, omega_ratio: 0.8, duration: 50.0}
# alpha: 0 — with the paper's α = 0.1 the projection runs of this reconstruction diverge (docs/experiments.md)
methods:
  - {name: wcsph, axes: {particles: [288, 450, 800, 1250, 1800, 3200]}}
  # ISPH and CISPH2 with the water-level wall rules of ISPH_R below and the particle-scale gradient term
  # (`gradient_stabilisation: 1`, not in the paper), which removes the step's own growing surface mode
  # (docs/experiments.md, "The step's own growth factor"); with the defaults they left the tank at
  # t~ = 2.6–7.1. Up to M = 1800 here; M = 3200 … 7200 are in sloshing_small_full.yaml (time budget)
  - {name: isph, params: {alpha: 0.0, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, gradient_stabilisation: 1.0}, axes: {particles: [288, 450, 800, 1250, 1800]}}
  - {name: cisph2, params: {alpha: 0.0, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, gradient_stabilisation: 1.0}, axes: {particles: [288, 450, 800, 1250, 1800]}}
  # ISPH_R with the corrected gradient, the wall particles at and above the water level at p = 0 and out of
  # the rows and of the free-surface census, θ = 2 and Lind et al.'s particle shifting (none of it in the
  # paper): with the defaults it leaves the tank like ISPH and CISPH2; with these it runs every M to t~ = 50,
  # and its wall column follows theory as closely as the interior up to M = 5000 (E_rη 1.2–1.8e-4). At
  # M = 7200 the column breaks up late (7.6e-4). Without the shifting the break-up starts earlier at
  # M ≥ 3200: a particle of the second row is flagged as surface by the density test (docs/experiments.md,
  # "The wall at the water level", "ISPH_R's break-up in the small sloshing")
  - {name: isph_r, params: {alpha: 0.0, pressure_gradient: corrected, surface_walls: absent, wall_surface: above_fluid, fs_wall_directions: neumann, stabilisation: 2.0, shifting: lind2012}}
axes:
  particles: [288, 450, 800, 1250, 1800, 3200, 5000, 7200]
outputs:
  interval: 0.01
  snapshots: [25.0, 50.0]
figures:
  # Fig. 17: η at the left wall against linear theory at several M, one figure per method
  - {kind: time_history, probe: eta_over_d, filter: {method: wcsph, particles: [288, 800, 3200, 7200]}, name: fig17_eta_wcsph}
  - {kind: time_history, probe: eta_over_d, filter: {method: isph, particles: [288, 800, 3200, 7200]}, name: fig17_eta_isph}
  - {kind: time_history, probe: eta_over_d, filter: {method: cisph2, particles: [288, 800, 3200, 7200]}, name: fig17_eta_cisph2}
  - {kind: time_history, probe: eta_over_d, filter: {method: isph_r, particles: [288, 800, 3200, 7200]}, name: fig17_eta_isph_r}
  # Fig. 18: the methods at M = 800
  - {kind: time_history, probe: eta_over_d, filter: {particles: 800}, name: fig18_eta_m800}
  # diagnostic: the same at the quarter column, away from the wall's boundary particles
  - {kind: time_history, probe: eta_quarter_over_d, filter: {particles: 800}, name: quarter_eta_m800}
  - {kind: convergence, metric: e_r_eta_quarter, name: quarter_error_vs_s}
  # Fig. 19: log E_rη against log s; Fig. 20: log E_rη against log CPU time
  - {kind: convergence, metric: e_r_eta, name: fig19_error_vs_s}
  - {kind: error_vs_cpu, metric: e_r_eta, name: fig20_error_vs_cpu}
  # the headline numbers (§12.4) beside the paper's: log10 s at log10 E_rη = −3.4, CPU at −3.35
  - kind: level_crossing
    metric: e_r_eta
    log10_level: -3.4
    x: s
    reference: {isph_r: -1.62, cisph2: -1.85, isph: -1.86, wcsph: -1.96}
    reference_label: "Zheng, Ma & Duan (2014) Fig. 19"
    name: headline_s_at_log_e_-3.4
  - kind: level_crossing
    metric: e_r_eta
    log10_level: -3.35
    x: cpu
    reference: {isph_r: 2.76, cisph2: 3.24, isph: 3.19, wcsph: 3.70}
    reference_label: "Zheng, Ma & Duan (2014) Fig. 20 (CPU of their 2014 machine)"
    name: headline_cpu_at_log_e_-3.35
  # a check of the probe: the top of the fluid in the wall column at each time (Eulerian, `eta_top_over_d`),
  # whichever particle is there; `eta_over_d` follows the particle that was on top at t = 0
  - {kind: time_history, probe: eta_top_over_d, filter: {particles: 800}, name: top_eta_m800}
  - {kind: snapshot, time: 50.0, filter: {particles: 800}, name: snapshot_m800_t50}
