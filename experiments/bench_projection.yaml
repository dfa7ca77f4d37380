# Benchmark (issue: projection methods): dam break B, M = 7200, 2000 steps of dt~ = 0.002 to t~ = 4, ISPH and
# CISPH2 (the paper's Table 1: 1893 s and 2046 s). `make bench` runs it at 2 threads, one job at a time:
#   isphr-batch run experiments/bench_projection.yaml --jobs 2 --shard 0/2 (then --shard 1/2)
# A run that stops on a physics failure still reports its steps and its time per step.
name: bench_projection
case:
  name: dam_break
  params: {particles: 7200, top_wall: true}
# alpha: 0 (divergence-free PPE): α = 0.1 diverges in this reconstruction (docs/experiments.md)
# shifting: lind2012, as in experiments/table1.yaml: without it both runs stop on a physics failure
# before t~ = 2 (docs/experiments.md)
# solver: bicgstab_jacobi, coarse_correction: coarse_first: BiCGSTAB with the two-level preconditioner
# (a coarse solve on aggregates of unknowns, then Jacobi), as in experiments/table1.yaml (same tolerance;
# the default is ILU(0) with no coarse correction)
methods:
  - {name: isph, params: {alpha: 0.0, shifting: lind2012, solver: bicgstab_jacobi, coarse_correction: coarse_first}}
  - {name: cisph2, params: {alpha: 0.0, shifting: lind2012, solver: bicgstab_jacobi, coarse_correction: coarse_first}}
t_end: 4.0
outputs:
  interval: 0.002   # every step, so the p2 roughness of dam break B comes out too
