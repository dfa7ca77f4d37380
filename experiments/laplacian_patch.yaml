# Laplacian patch test on disordered particles (docs/method.md §12.0, paper Figs. 1–3):
# f = cos(4πx + 8πy) on [2,3]², errors in [2.2, 2.8]², normalised by 80π².
# ISPH (20a), CISPH1 (20b+20c), CISPH2 (20b+20d), and ISPH_R's circle-mean estimator with
# linear and quadratic MLS (§6.5 diagnostic, beyond the paper). 1500 jobs, under a minute on 2 cores.
name: laplacian_patch
case:
  name: laplacian_patch
axes:
  operator: [isph, cisph1, cisph2, rankine_linear, rankine_quadratic]
  cells: [10, 20, 30, 40, 50, 60, 70, 80, 90, 100]   # s = 1/cells
  k: [0.0, 0.2, 0.4, 0.8, 1.0, 1.2]
  seed: [1, 2, 3, 4, 5]
figures:
  - {kind: convergence, metric: e_ave, filter: {k: 0.8}, name: fig1_average_error_vs_s}
  - {kind: convergence, metric: e_max, filter: {k: 0.8}, name: fig1_maximum_error_vs_s}
  - {kind: metric_vs_parameter, metric: e_ave, x: k, filter: {cells: 100}, name: fig2_average_error_vs_k}
  - {kind: metric_vs_parameter, metric: e_max, x: k, filter: {cells: 100}, name: fig2_maximum_error_vs_k}
  - kind: histogram
    column: error
    bin_width: 0.1
    bins: 10
    filter: {cells: 100, k: 1.2, operator: [isph, cisph1, cisph2]}
    name: fig3_error_histogram
