#!/usr/bin/env bash
# Speed benchmarks through the runner, one job at a time: the WCSPH experiments at 1 and 2 threads, the
# projection ones (ISPH, CISPH2: 2000 steps; ISPH_R: 500 steps) at 2 threads, then a table of wall time,
# steps, time per step, MIPPS and the phase split (neighbours, assembly or interactions, solve, rest) in
# results/bench/bench.md, with the ratio to the paper's Table 1 for the dam break B runs.
# BENCH_ONLY=projection (or wcsph) runs one group only. A job that stops on a physics failure is listed
# with the steps it did; its time per step is over those steps.
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${CARGO_TARGET_DIR:-target}/release/isphr-batch"
out=results/bench
only="${BENCH_ONLY:-all}"
mkdir -p "$out"
if [ "$only" != projection ]; then
  for exp in bench_wcsph bench_wcsph_h13; do
    for t in 1 2; do
      "$bin" run "experiments/$exp.yaml" --force --quiet --jobs "$t" --out "$out/$exp-t$t"
    done
  done
fi
if [ "$only" != wcsph ]; then
  # one shard per job, so each job gets both threads
  for exp in bench_projection:2 bench_isph_r:1; do
    name="${exp%%:*}"
    shards="${exp##*:}"
    for ((s = 0; s < shards; s++)); do
      "$bin" run "experiments/$name.yaml" --force --quiet --jobs 2 --shard "$s/$shards" --out "$out/$name-t2" ||
        true # a failed job is a result here (its reason is in the table)
    done
  done
fi
python3 - "$out" <<'PY' || "$bin" status "$out"/bench_wcsph-t1
import json, glob, os, re, sys, platform
out = sys.argv[1]
# the paper's Table 1 (s), dam break B at M = 7200 to t~ = 4
paper = {"wcsph": 4086.0, "isph": 1893.0, "cisph2": 2046.0, "isph_r": 1641.0}
rows = []
for f in sorted(glob.glob(os.path.join(out, "*-t*", "jobs", "*", "job.json"))):
    r = json.load(open(f))
    exp = f.split(os.sep)[-4]
    steps = max(r["steps"], 1)
    ratio = ""
    if exp.startswith(("bench_projection", "bench_isph_r")) and r["method"] in paper:
        if r["steps"] == r["n_steps"]:
            ratio = "%.1f" % (paper[r["method"]] / r["wall_s"])
        else:
            ratio = "(%.1f)" % (paper[r["method"]] / (r["wall_s"] / steps * r["n_steps"]))
    status = r["status"]
    if status != "ok":
        # "diverged: fluid particle left the tank at particle 61 (x = …) at step 16, t~ = 0.0320" → short form
        why = re.sub(r"\s*\(.*?\)", "", r["reason"]).split(" at step")[0]
        when = re.search(r"t~ = ([0-9.]+)", r["reason"])
        status = "failed" + (" at t~ = " + when.group(1) if when else "") + ": " + why.replace("|", "/")[:80]
    rows.append((exp, r["method"], r["threads"], r["fluid_particles"], r["total_particles"],
                 "%d/%d" % (r["steps"], r["n_steps"]), r["wall_s"], 1e3 * r["wall_s"] / steps, r["mipps"],
                 r["neighbour_pairs_per_s_millions"], r["t_neighbours"], r["t_assembly"], r["t_solve"],
                 r["t_rest"], r["solver_iterations"] / steps, ratio, status))
cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), platform.processor())
lines = [f"# Benchmarks ({cpu}, {os.cpu_count()} cores)", "",
         "Phase times are totals over the run (s); for WCSPH `assembly` is the interaction loop. Paper ratio: the",
         "paper's Table 1 time over this wall time (in brackets, extrapolated per step when the run stopped early).", "",
         "| experiment | method | threads | M | particles | steps | wall (s) | ms/step | MIPPS | neighbour pairs/s (M) | neighbours (s) | assembly (s) | solve (s) | rest (s) | solver its/step | paper ratio | status |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
for r in rows:
    lines.append("| %s | %s | %d | %d | %d | %s | %.2f | %.1f | %.3f | %.1f | %.2f | %.2f | %.2f | %.2f | %.1f | %s | %s |" % r)
open(os.path.join(out, "bench.md"), "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
PY
