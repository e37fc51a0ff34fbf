#!/usr/bin/env bash
# What each part of the hardware costs: flies campaigns/flight_hardware.yaml cut after each
# of its sections (none = the paper's continuous loop on the same scenarios, then
# + flight_software, + actuators, + navigation = the whole file) and prints, per variant
# and controller, the settled fraction of each error and its median steady peak, from
# summary.parquet (README, "Robustness to hardware").
#
#   bash benches/hardware_ablation.sh [RUNS]      # default 1000
#
# Needs python3 with pyarrow.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/prox-mc-target}"
cargo build --locked --quiet
bin="$CARGO_TARGET_DIR/debug/prox-mc"
runs=${1:-1000}
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
file=campaigns/flight_hardware.yaml
# the continuous loop needs the AFT's RK4 step limit: fly it at robustness.yaml's 1 ms
sed -e '/^flight_software:/,$d' -e 's/^  step_s: .*/  step_s: 0.001/' "$file" > "$work/none.yaml"
sed -e '/^actuators:/,$d' "$file" > "$work/flight_software.yaml"
sed -e '/^navigation:/,$d' "$file" > "$work/actuators.yaml"
cp "$file" "$work/navigation.yaml"
for v in none flight_software actuators navigation; do
  "$bin" run "$work/$v.yaml" --runs "$runs" --out "$work/out-$v" --quiet --no-plots >/dev/null || [ $? -eq 1 ]
done
python3 - "$work" <<'PY'
import sys
import pyarrow.parquet as pq
work = sys.argv[1]
label = {"none": "continuous loop", "flight_software": "+ 20 Hz flight software, 1 period latency",
         "actuators": "+ actuators", "navigation": "+ navigation (the whole file)"}
names = {"aft": "AFT", "pd_hinf": "PD-H∞"}
errors = ["q_e", "w_e", "r_e", "v_e"]
print("| loop | controller | " + " | ".join(f"{e} settled" for e in errors) + " | "
      + " | ".join(f"{e} steady peak p50" for e in errors) + " |")
print("|---|---|" + "---|" * 8)
for v in ["none", "flight_software", "actuators", "navigation"]:
    rows = pq.read_table(f"{work}/out-{v}/summary.parquet").to_pylist()
    for c in ["aft", "pd_hinf"]:
        by = {r["metric"]: r for r in rows if r["controller"] == c}
        settled = [f"{100 * by[f'{e}_settle_s']['settled_fraction']:.1f}%" for e in errors]
        peaks = [f"{by[f'{e}_steady_peak']['p50']:.3g}" for e in errors]
        print(f"| {label[v]} | {names[c]} | " + " | ".join(settled) + " | " + " | ".join(peaks) + " |")
PY
