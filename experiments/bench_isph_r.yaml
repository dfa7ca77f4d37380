# Benchmark (issue 6): ISPH_R on dam break B (closed tank), M = 7200, 500 steps of dt~ = 0.008 to t~ = 4 (the
# paper's Table 1: 1641 s). `make bench` runs it at 2 threads, one job at a time; see scripts/bench.sh.
# alpha: 0 as in bench_projection.yaml. A run that stops on a physics failure still reports its steps and
# its time per step.
name: bench_isph_r
case:
  name: dam_break
  params: {particles: 7200, top_wall: true}
# shifting, θ = 2 and the collision model at 1.0 s, as in experiments/table1.yaml (without the collision
# model it stops after the impact, t~ ≈ 1.6), and the solver settings of bench_projection.yaml
# (BiCGSTAB with Jacobi and the coarse correction)
methods:
  - {name: isph_r, params: {alpha: 0.0, shifting: lind2012, stabilisation: 2.0, solver: bicgstab_jacobi, coarse_correction: coarse_first, collision_distance: 1.0}}
t_end: 4.0
outputs:
  interval: 0.008   # every step
