#!/usr/bin/env bash
# Campaign benchmark: scenario pairs per second (AFT and PD-H-infinity on the same
# scenario) and peak resident memory of `prox-mc run campaigns/robustness.yaml` (or
# `$CAMPAIGN`), for each
# run count given (default: 1000 20000). Builds the one profile the README and CI use.
#
#   bash benches/campaign.sh            # 1000 and 20000 runs
#   bash benches/campaign.sh 1000       # one size
#   CAMPAIGN=flight_hardware bash benches/campaign.sh 1000
#                                       # another shipped campaign (default robustness)
#   BENCH_HORIZON_S=1 bash benches/campaign.sh 1000 20000 100000
#                                       # memory only: a 1 s horizon (same draws), so
#                                       # that large campaigns take seconds
#
# Prints one markdown row per size: runs, wall s, pairs/s, threads, CPU-to-wall speedup,
# the time spent on sensitivity.parquet, the figures and report.html (manifest
# `figures_wall_s`) and its share of the whole command, the peak resident set at the end
# of the flight (manifest `vm_hwm_after_flight_kib`, before the statistics phase) and
# over the whole process (GNU time), in MiB. Needs GNU time (/usr/bin/time, Debian package `time`) and python3.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/prox-mc-target}"
cargo build --locked --quiet
bin="$CARGO_TARGET_DIR/debug/prox-mc"
sizes=("$@")
[ ${#sizes[@]} -eq 0 ] && sizes=(1000 20000)
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
name=${CAMPAIGN:-robustness}
campaign=campaigns/$name.yaml
if [ -n "${BENCH_HORIZON_S:-}" ]; then
  campaign="$work/$name-short.yaml"
  sed -e "s/^  horizon_s: .*/  horizon_s: $BENCH_HORIZON_S/" \
      -e "s/^  final_window_s: .*/  final_window_s: $(python3 -c "print($BENCH_HORIZON_S / 4)")/" \
      "campaigns/$name.yaml" > "$campaign"
  echo "(horizon $BENCH_HORIZON_S s: pairs/s are not comparable with the 40 s rows)"
fi
echo "| runs | wall [s] | pairs/s | threads | CPU/wall | figures + report [s] | share of total | peak RSS after flight [MiB] | peak RSS [MiB] |"
echo "|---|---|---|---|---|---|---|---|---|"
for n in "${sizes[@]}"; do
  out="$work/run-$n"
  # exit code 1 (a gate failed) is a result, not a benchmark failure
  /usr/bin/time -f "%M" -o "$work/rss-$n" "$bin" run "$campaign" --runs "$n" --out "$out" --quiet >/dev/null || [ $? -eq 1 ]
  python3 - "$out/manifest.json" "$work/rss-$n" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
rss_kib = int(open(sys.argv[2]).read().split()[-1])
flight = m.get("vm_hwm_after_flight_kib")
flight = f"{flight / 1024:.1f}" if flight else "n/a"
fig = m["figures_wall_s"]
share = 100 * fig / m["total_wall_s"]
print(f"| {m['runs']} | {m['wall_s']:.1f} | {m['runs_per_s']:.1f} | {m['threads']} | {m['cpu_to_wall_speedup']:.2f} | {fig:.2f} | {share:.1f}% | {flight} | {rss_kib / 1024:.1f} |")
PY
done
