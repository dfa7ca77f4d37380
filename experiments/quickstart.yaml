# Quickstart: the dam break (docs/method.md §12.1) with WCSPH at two particle counts, to
# t~ = 1.25 (T = 2.5, the end of the Martin & Moyce window). Runs in about a minute on 2 cores.
name: quickstart
description: dam break, WCSPH, M = 800 and 1800, front against Martin & Moyce (1952)
case:
  name: dam_break
  params:
    top_wall: true          # closed 2H x 2H tank (§12.2)
methods: [wcsph]            # dt~ defaults to the paper's 0.000313 (§11)
axes:
  particles: [800, 1800]
t_end: 1.25
outputs:
  interval: 0.01            # probes every 0.01 t~
  snapshots: [0.0, 0.6, 1.25]
figures:
  - kind: time_history
    probe: x_front_over_l
  - kind: time_history
    probe: y_top_over_h
  - kind: time_history
    probe: p1
  - kind: convergence
    metric: front_error_martin_moyce
  - kind: error_vs_cpu
    metric: front_error_martin_moyce
  - kind: snapshot
    time: 1.25
