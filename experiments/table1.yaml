# Table 1 of the paper (docs/method.md §12.2): dam break B (closed 2H × 2H tank, breaking), M = 7200,
# to t~ = 4, each method at its paper time step: SPH 0.000313 (12 771 steps), ISPH and CISPH2 0.002
# (2000), ISPH_R 0.008 (500). The `cpu_table` gives steps, wall and CPU seconds, ms per step and the
# ratio to ISPH_R beside the paper's 4086 / 1893 / 2046 / 1641 CPU seconds (their 2014 machine, one
# core; these runs use both cores). A job that fails part-way is listed with its steps done and its
# wall time projected to all its steps at the measured cost per step.
#
# Time them one at a time, each on both cores (`make table1` does this):
#   for i in 0 1 2 3; do isphr-batch run experiments/table1.yaml --shard $i/4 --jobs 2; done
#   isphr-batch merge results/table1 && isphr-batch plot results/table1
name: table1
description: Table 1, dam break B at M = 7200 to t~ = 4, SPH / ISPH / CISPH2 / ISPH_R at the paper's steps
case:
  name: dam_break
  params: {particles: 7200, top_wall: true}
# alpha: 0 for the projection methods: with the paper's α = 0.1 they diverge in this reconstruction
# (docs/experiments.md). Two additions that are not in the paper keep the runs going (docs/experiments.md):
# particle shifting for the projection methods (`shifting: lind2012`; without it ISPH and CISPH2 leave
# the tank at steps 904 and 772) and, for ISPH_R, the row stabilisation θ = 2 (`stabilisation: 2.0`;
# without it ISPH_R leaves at t~ ≈ 1.04) and the MPS particle collision model at 1.0 s
# (`collision_distance: 1.0`; without it ISPH_R leaves the tank at the impact, step 197; docs/experiments.md,
# "A collision model for ISPH_R").
# solver: bicgstab_jacobi with coarse_correction: coarse_first (solver settings, not physics): BiCGSTAB
# preconditioned by a coarse solve on aggregates of unknowns, then Jacobi on its residual. It takes 26–29 % fewer
# iterations than ILU(0) in two blocks relaxed to MILU(0.8) (the setting before 2026-12-22, kept in
# experiments/table1_ilu_modified.yaml) and 12–29 % less CPU time; the solves meet the same tolerance
# (docs/experiments.md, "Speed of the projection step", session 21).
methods:
  - {name: wcsph, dt: 0.000313}
  - {name: isph, dt: 0.002, params: {alpha: 0.0, shifting: lind2012, solver: bicgstab_jacobi, coarse_correction: coarse_first}}
  - {name: cisph2, dt: 0.002, params: {alpha: 0.0, shifting: lind2012, solver: bicgstab_jacobi, coarse_correction: coarse_first}}
  - {name: isph_r, dt: 0.008, params: {alpha: 0.0, shifting: lind2012, stabilisation: 2.0, solver: bicgstab_jacobi, coarse_correction: coarse_first, collision_distance: 1.0}}
t_end: 4.0
outputs:
  interval: 0.008
figures:
  - kind: cpu_table
    relative_to: isph_r
    reference: {wcsph: 4086, isph: 1893, cisph2: 2046, isph_r: 1641}
    reference_label: "Zheng, Ma & Duan (2014) Table 1, CPU seconds"
    name: table1
  - {kind: time_history, probe: p2}
