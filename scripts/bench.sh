#!/usr/bin/env bash
# Speed benchmarks through the runner: each bench experiment at 1 and 2 threads, one job at a
# time, then a table of wall time, steps, MIPPS and the phase split in results/bench/bench.md.
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${CARGO_TARGET_DIR:-target}/release/isphr-batch"
out=results/bench
mkdir -p "$out"
for exp in bench_wcsph bench_wcsph_h13; do
  for t in 1 2; do
    "$bin" run "experiments/$exp.yaml" --force --quiet --jobs "$t" --out "$out/$exp-t$t"
  done
done
python3 - "$out" <<'PY' || "$bin" status "$out"/bench_wcsph-t1
import json, glob, os, sys, platform
out = sys.argv[1]
rows = []
for f in sorted(glob.glob(os.path.join(out, "*-t*", "jobs", "*", "job.json"))):
    r = json.load(open(f))
    exp = f.split(os.sep)[-4]
    rows.append((exp, r["threads"], r["fluid_particles"], r["total_particles"], r["steps"], r["wall_s"], r["mipps"],
                 r["neighbour_pairs_per_s_millions"], r["t_neighbours"], r["t_assembly"], r["t_rest"]))
cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), platform.processor())
lines = [f"# Benchmarks ({cpu}, {os.cpu_count()} cores)", "",
         "| experiment | threads | M | particles | steps | wall (s) | MIPPS | neighbour pairs/s (M) | neighbours (s) | interactions (s) | rest (s) |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
for r in rows:
    lines.append("| %s | %d | %d | %d | %d | %.2f | %.3f | %.1f | %.2f | %.2f | %.2f |" % r)
open(os.path.join(out, "bench.md"), "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
PY
