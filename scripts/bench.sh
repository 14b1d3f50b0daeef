#!/usr/bin/env bash
# Measure keepout's speed on this machine and keep the numbers:
#   bench/results/NAME-end-to-end.csv  keepout bench (medians of 5 repeats of 2 s)
#   bench/results/NAME-micro.csv       Google Benchmark (median and sd of 5 repetitions)
# NAME defaults to cpp-<cores>core. Run on a quiet machine; see docs/PERFORMANCE.md.
set -euo pipefail
name=${1:-cpp-$(nproc)core}
build=${BUILD:-build/release}
out=bench/results
mkdir -p "$out"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

"$build/keepout" bench --seconds 2 --repeats 5 --csv > "$tmp/e2e.csv"
# JSON, not Google Benchmark's CSV: its CSV reporter refuses counters that only some benchmarks have
"$build/keepout_bench" --benchmark_repetitions=5 --benchmark_min_time=0.5 \
  --benchmark_report_aggregates_only=true --benchmark_format=json > "$tmp/micro.json"
/usr/bin/python3 - "$tmp/micro.json" > "$tmp/micro.csv" <<'PY'
import json, sys
runs = json.load(open(sys.argv[1]))["benchmarks"]
agg = {}
for r in runs:
    if r.get("run_type") != "aggregate":
        continue
    b = agg.setdefault(r["run_name"], {"reps": r["repetitions"]})
    b[r["aggregate_name"]] = r
print("benchmark,median_ns,stddev_ns,repetitions,decisions_per_second")
for name, b in agg.items():
    med, sd = b["median"], b["stddev"]
    rate = med.get("decisions_per_second")
    print(f"{name},{med['real_time']:.1f},{sd['real_time']:.1f},{b['reps']},{'' if rate is None else round(rate)}")
PY
mv "$tmp/e2e.csv" "$out/$name-end-to-end.csv"
mv "$tmp/micro.csv" "$out/$name-micro.csv"
cat "$out/$name-end-to-end.csv" "$out/$name-micro.csv"
