# The relaxed modified ILU(0), MILU(ω) (`ilu_modified`, docs/experiments.md "Speed of the projection
# step"), on the Table-1 runs of ISPH, CISPH2 and ISPH_R (experiments/table1.yaml's keys): ω = 0 is plain
# ILU(0), the default. A solver setting, not physics: every solve meets the same tolerance, so ω changes the
# iterations and the time, and the trajectory only as far as perturbations below the tolerance grow.
# The iteration counts do not depend on the thread count; for wall times run one job at a time on both
# cores (`--shard I/18 --jobs 2`), as `make table1` does.
name: table1_ilu_modified
description: Table 1 (dam break B, M = 7200, to t~ = 4) for ISPH, CISPH2 and ISPH_R over MILU's ω
case:
  name: dam_break
  params: {particles: 7200, top_wall: true}
methods:
  - {name: isph, dt: 0.002, params: {alpha: 0.0, shifting: lind2012, ilu_blocks: 2}}
  - {name: cisph2, dt: 0.002, params: {alpha: 0.0, shifting: lind2012, ilu_blocks: 2}}
  - {name: isph_r, dt: 0.008, params: {alpha: 0.0, shifting: lind2012, stabilisation: 2.0, ilu_blocks: 2, collision_distance: 1.0}}
axes:
  ilu_modified: [0.0, 0.5, 0.7, 0.8, 0.9, 1.0]
t_end: 4.0
outputs:
  interval: 0.008
figures:
  - {kind: time_history, probe: p2, filter: {method: isph_r}, group_by: ilu_modified, name: p2_isph_r_by_omega}
