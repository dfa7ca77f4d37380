# Benchmark (issue 2): WCSPH dam break, M = 7200, 1000 steps of dt~ = 0.000313, at h = 1.8 s.
# `make bench` runs it at 1 and 2 threads; see scripts/bench.sh.
name: bench_wcsph
case:
  name: dam_break
  params: {particles: 7200}
methods: [wcsph]
t_end: 0.313
outputs:
  interval: 0.1
