# The coarse correction of the pressure solve (`coarse_correction: coarse_first` over Jacobi, as in
# experiments/table1.yaml; docs/experiments.md, "A coarse correction of the preconditioner") on the Table-1
# runs of ISPH, CISPH2 and ISPH_R, over the aggregation's strength threshold (`coarse_strength`; 0.25 is
# the default). A solver setting, not physics: every solve meets the same tolerance, so the strength
# changes the number of aggregates, the iterations and the time, and the trajectory only as far as
# perturbations below the tolerance grow. The iteration counts do not depend on the thread count; for wall
# times run one job at a time on both cores (`--shard I/9 --jobs 2`), as `make table1` does.
name: table1_coarse_strength
description: Table 1 (dam break B, M = 7200, to t~ = 4) for ISPH, CISPH2 and ISPH_R over the coarse correction's strength
case:
  name: dam_break
  params: {particles: 7200, top_wall: true}
methods:
  - {name: isph, dt: 0.002, params: {alpha: 0.0, shifting: lind2012, solver: bicgstab_jacobi, coarse_correction: coarse_first}}
  - {name: cisph2, dt: 0.002, params: {alpha: 0.0, shifting: lind2012, solver: bicgstab_jacobi, coarse_correction: coarse_first}}
  - {name: isph_r, dt: 0.008, params: {alpha: 0.0, shifting: lind2012, stabilisation: 2.0, solver: bicgstab_jacobi, coarse_correction: coarse_first, collision_distance: 1.0}}
axes:
  coarse_strength: [0.1, 0.25, 0.5]
t_end: 4.0
outputs:
  interval: 0.008
figures:
  - {kind: time_history, probe: p2, filter: {method: isph_r}, group_by: coarse_strength, name: p2_isph_r_by_strength}
  - {kind: cpu_table, relative_to: isph_r, name: cost_by_strength}
