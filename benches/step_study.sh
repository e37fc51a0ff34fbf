#!/usr/bin/env bash
# Step-size study: fly paper case 1 (`sim`) and the first RUNS runs of robustness.yaml
# (`run`) at each RK4 step, and compare every metric with the finest step's.
#
#   bash benches/step_study.sh              # steps 0.25 0.5 1 1.25 2 2.5 ms, 200 runs
#   RUNS=1000 STEPS="0.25 1 2.5" bash benches/step_study.sh
#   CAMPAIGN=flight_hardware STEPS="1.25 2.5 5" bash benches/step_study.sh   # the sampled-data loop
#
# With CAMPAIGN (a shipped campaign other than robustness, e.g. one without a nominal
# scenario) only its `run` is studied; the sim columns then print "-".
# Prints, per step and for each of the two: the largest relative difference of any
# per-run metric from the reference step's (settling times of runs that settle at both
# steps, steady peaks and rms, effort, the safety metrics), the fraction of (run, metric) values within 0.1%,
# the runs whose settled / not-settled verdict differs, and the largest relative
# difference of any summary.parquet statistic. Needs python3 with pyarrow.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/prox-mc-target}"
cargo build --locked --quiet
bin="$CARGO_TARGET_DIR/debug/prox-mc"
steps=(${STEPS:-0.25 0.5 1 1.25 2 2.5})
runs=${RUNS:-200}
campaign=${CAMPAIGN:-robustness}
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
for ms in "${steps[@]}"; do
  s=$(python3 -c "print($ms / 1000)")
  for c in paper_case1 "$campaign"; do
    sed -e "s/^  step_s: .*/  step_s: $s/" "campaigns/$c.yaml" > "$work/$c-$ms.yaml"
  done
  if [ "$campaign" = robustness ]; then
    "$bin" sim "$work/paper_case1-$ms.yaml" --out "$work/sim-$ms" --no-plots >/dev/null
  fi
  "$bin" run "$work/$campaign-$ms.yaml" --runs "$runs" --out "$work/run-$ms" --quiet --no-plots >/dev/null || [ $? -eq 1 ]
done
python3 - "$work" "$campaign" "${steps[@]}" <<'PY'
import sys, math, os
import pyarrow.parquet as pq
work, campaign, steps = sys.argv[1], sys.argv[2], sys.argv[3:]
ref = steps[0]
def metrics(table):
    return [c for c in table.column_names if c.endswith(("_settle_s", "_steady_peak", "_steady_rms")) or c in
            ("force_impulse_ns", "torque_impulse_nms", "force_peak_n", "torque_peak_nm", "delta_v_m_s",
             "min_separation_m", "min_separation_t_s", "keep_out_time_s", "corridor_violation_time_s",
             "max_closing_speed_m_s")]
def compare(kind, ms):
    a = pq.read_table(f"{work}/{kind}-{ref}/runs.parquet").to_pylist()
    b = pq.read_table(f"{work}/{kind}-{ms}/runs.parquet").to_pylist()
    worst, where, n, ok, flips = 0.0, "", 0, 0, 0
    over = {}
    for ra, rb in zip(a, b):
        assert (ra["run"], ra["controller"]) == (rb["run"], rb["controller"])
        for m in metrics_of:
            x, y = ra[m], rb[m]
            if (x is None) != (y is None):
                flips += 1
                continue
            if x is None:
                continue
            d = abs(y - x) / max(abs(x), 1e-300)
            n += 1
            ok += d <= 1e-3
            if d > 1e-3:
                key = f"{ra['controller']} {m}"
                over[key] = over.get(key, 0) + 1
            if d > worst:
                worst, where = d, f"run {ra['run']} {ra['controller']} {m}"
    beyond[(kind, ms)] = over
    return worst, where, ok / max(n, 1), flips
beyond = {}
def summary_worst(ms):
    a = pq.read_table(f"{work}/run-{ref}/summary.parquet").to_pylist()
    b = pq.read_table(f"{work}/run-{ms}/summary.parquet").to_pylist()
    worst, where = 0.0, ""
    for ra, rb in zip(a, b):
        for k, x in ra.items():
            y = rb[k]
            if isinstance(x, float) and isinstance(y, float) and math.isfinite(x) and math.isfinite(y) and x != 0:
                d = abs(y - x) / abs(x)
                if d > worst:
                    worst, where = d, f"{ra['controller']} {ra['metric']} {k}"
            elif x != y and not (isinstance(x, float) and isinstance(y, float) and math.isinf(x) and math.isinf(y)):
                if isinstance(x, (int, float)) or isinstance(y, (int, float)):
                    worst, where = math.inf, f"{ra['controller']} {ra['metric']} {k}: {x} vs {y}"
    return worst, where
metrics_of = metrics(pq.read_table(f"{work}/run-{ref}/runs.parquet"))
print(f"reference step {ref} ms; {campaign}.yaml runs 0..{pq.read_metadata(f'{work}/run-{ref}/runs.parquet').num_rows // 2}")
print("| step [ms] | sim: largest rel. diff | sim: settled flips | run: largest rel. diff (where) | run: values within 0.1% | run: settled flips | summary: largest rel. diff (where) |")
print("|---|---|---|---|---|---|---|")
for ms in steps[1:]:
    sw, sf = (compare("sim", ms)[::3] if os.path.exists(f"{work}/sim-{ref}") else ("-", "-"))
    sw = sw if isinstance(sw, str) else f"{sw:.2e}"
    rw, rwhere, rok, rf = compare("run", ms)
    qw, qwhere = summary_worst(ms)
    print(f"| {ms} | {sw} | {sf} | {rw:.2e} ({rwhere}) | {100 * rok:.2f}% | {rf} | {qw:.2e} ({qwhere}) |")
print()
print("(run, metric) values more than 0.1% from the reference, by controller and metric:")
for ms in steps[1:]:
    over = beyond[("run", ms)]
    text = ", ".join(f"{k} {v}" for k, v in sorted(over.items(), key=lambda kv: -kv[1])) or "none"
    print(f"- {ms} ms: {text}")
PY
