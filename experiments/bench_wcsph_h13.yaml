# Benchmark (issue 2): WCSPH dam break, M = 7200, 1000 steps of dt~ = 0.000313, at h = 1.3 s (about 21 neighbours).
# `make bench` runs it at 1 and 2 threads; see scripts/bench.sh.
name: bench_wcsph_h13
case:
  name: dam_break
  params: {particles: 7200, h_over_s: 1.3}
methods: [wcsph]
t_end: 0.313
outputs:
  interval: 0.1
