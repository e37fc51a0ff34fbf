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
#   BASELINE=2df3485 ROUNDS=3 bash benches/campaign.sh 1000
#                                       # this tree against another commit, in one run
#                                       # on this machine (README, "Speed and memory")
#   BASELINE=2df3485 CURRENT_RUSTFLAGS="-C target-cpu=x86-64-v4" bash benches/campaign.sh 1000
#                                       # this tree built for AVX-512 (into
#                                       # $CURRENT_TARGET_DIR, default the target
#                                       # directory with "-rustflags" appended), the
#                                       # baseline as the repository builds it
#                                       # (CURRENT_RUSTFLAGS replaces the repository's
#                                       # target-cpu flag: name the target CPU in it; a
#                                       # RUSTFLAGS already set applies to the baseline)
#
# Prints one markdown row per size (per build and round with BASELINE): runs, wall s, pairs/s, threads, CPU-to-wall speedup,
# the time spent on sensitivity.parquet, the figures and report.html (manifest
# `figures_wall_s`) and its share of the whole command, the peak resident set at the end
# of the flight (manifest `vm_hwm_after_flight_kib`, before the statistics phase) and
# over the whole process (GNU time), in MiB. Needs GNU time (/usr/bin/time, Debian package `time`) and python3.
#
# With BASELINE=REV (a commit), the commit is built in a temporary git worktree into the
# same target directory (only prox-mc itself is rebuilt), and its binary and this tree's
# fly each size ROUNDS times (default 3), alternately (baseline, this tree, baseline, ...),
# so that both builds see the same machine; each row names its build, and a last line per
# size gives this tree's mean pairs/s over the baseline's. Every row also checks that
# both builds wrote the same runs.parquet (byte for byte), and stops if not.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/prox-mc-target}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
builds=(current)
if [ -n "${BASELINE:-}" ]; then
  rev=$(git rev-parse --verify "$BASELINE^{commit}")
  git worktree add --quiet --detach "$work/baseline-src" "$rev"
  trap 'git worktree remove --force "$work/baseline-src" 2>/dev/null; rm -rf "$work"' EXIT
  (cd "$work/baseline-src" && cargo build --locked --quiet --bin prox-mc)
  cp "$CARGO_TARGET_DIR/debug/prox-mc" "$work/prox-mc-baseline"
  # Both trees share the build script's output (one package): make it run again here, so
  # that this tree's binary records this tree's commit (src/build.rs), not the baseline's.
  touch src/build.rs
  builds=(baseline current)
  echo "baseline: $(git log -1 --format='%h %s' "$rev" | cut -c1-80)"
fi
if [ -n "${CURRENT_RUSTFLAGS:-}" ]; then
  # this tree only, with other compiler flags, in a target directory of its own (a change
  # of flags rebuilds every dependency); the baseline keeps the repository's flags
  current_target="${CURRENT_TARGET_DIR:-$CARGO_TARGET_DIR-rustflags}"
  RUSTFLAGS="$CURRENT_RUSTFLAGS" CARGO_TARGET_DIR="$current_target" cargo build --locked --quiet --bin prox-mc
  cp "$current_target/debug/prox-mc" "$work/prox-mc-current"
  echo "this tree (\"current\" below) built with RUSTFLAGS=\"$CURRENT_RUSTFLAGS\""
else
  cargo build --locked --quiet
  cp "$CARGO_TARGET_DIR/debug/prox-mc" "$work/prox-mc-current"
fi
sizes=("$@")
[ ${#sizes[@]} -eq 0 ] && sizes=(1000 20000)
rounds=${ROUNDS:-1}
[ -n "${BASELINE:-}" ] && rounds=${ROUNDS:-3}
echo "CPU: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //'), $(grep -m1 'cpu MHz' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //') MHz (/proc/cpuinfo), $(nproc) CPUs"
name=${CAMPAIGN:-robustness}
campaign=campaigns/$name.yaml
if [ -n "${BENCH_HORIZON_S:-}" ]; then
  campaign="$work/$name-short.yaml"
  sed -e "s/^  horizon_s: .*/  horizon_s: $BENCH_HORIZON_S/" \
      -e "s/^  final_window_s: .*/  final_window_s: $(python3 -c "print($BENCH_HORIZON_S / 4)")/" \
      "campaigns/$name.yaml" > "$campaign"
  echo "(horizon $BENCH_HORIZON_S s: pairs/s are not comparable with the 40 s rows)"
fi
echo "| build | runs | wall [s] | pairs/s | threads | CPU/wall | figures + report [s] | share of total | peak RSS after flight [MiB] | peak RSS [MiB] |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for n in "${sizes[@]}"; do
  for ((round = 1; round <= rounds; round++)); do
    for b in "${builds[@]}"; do
      out="$work/run-$n-$b"
      rm -rf "$out"
      # exit code 1 (a gate failed) is a result, not a benchmark failure
      /usr/bin/time -f "%M" -o "$work/rss-$n" "$work/prox-mc-$b" run "$campaign" --runs "$n" --out "$out" --quiet >/dev/null || [ $? -eq 1 ]
      python3 - "$b" "$out/manifest.json" "$work/rss-$n" "$work/pairs-$n-$b" <<'PY'
import json, sys
build, manifest, rss, pairs = sys.argv[1:]
m = json.load(open(manifest))
rss_kib = int(open(rss).read().split()[-1])
flight = m.get("vm_hwm_after_flight_kib")
flight = f"{flight / 1024:.1f}" if flight else "n/a"
fig = m["figures_wall_s"]
share = 100 * fig / m["total_wall_s"]
open(pairs, "a").write(f"{m['runs_per_s']}\n")
print(f"| {build} | {m['runs']} | {m['wall_s']:.1f} | {m['runs_per_s']:.1f} | {m['threads']} | {m['cpu_to_wall_speedup']:.2f} | {fig:.2f} | {share:.1f}% | {flight} | {rss_kib / 1024:.1f} |")
PY
    done
    if [ ${#builds[@]} -eq 2 ] && ! cmp -s "$work/run-$n-baseline/runs.parquet" "$work/run-$n-current/runs.parquet"; then
      echo "runs.parquet differs between the baseline and this tree at $n runs" >&2
      exit 1
    fi
  done
  if [ ${#builds[@]} -eq 2 ]; then
    python3 - "$n" "$work/pairs-$n-baseline" "$work/pairs-$n-current" <<'PY'
import statistics, sys
n, base, cur = sys.argv[1], *[[float(x) for x in open(f)] for f in sys.argv[2:]]
b, c = statistics.mean(base), statistics.mean(cur)
print(f"{n} runs: this tree {c:.1f} pairs/s, baseline {b:.1f} (means of {len(cur)} and {len(base)}): {c / b:.2f}x; runs.parquet byte-identical")
PY
  fi
done
