#!/usr/bin/env bash
# The output contract: the Parquet files and best.yaml of the shipped campaigns must be
# byte-identical between two builds unless an issue changes them. Runs both binaries on
# ci_smoke, robustness --runs 200 (RUNS=N for another count), flight_hardware --runs 100
# (the sampled-data loop), tune_aft_halving and both paper cases (`sim`), then compares
# runs.parquet, summary.parquet, paired.parquet, traces.parquet, trace.parquet,
# tune.parquet, tune_runs.parquet and best.yaml byte for byte.
#
#   bash benches/contract.sh OLD_BINARY NEW_BINARY [WORK_DIR]
#   RUNS=500 PROX_MC_LANE_WIDTH=8 bash benches/contract.sh OLD NEW   # another lane width
#
# Prints the wall time of each binary's flights and their ratio (the same work, one after
# the other, on one machine), then one line per file (identical / DIFFERS), and exits 1 if
# any differs. With ADDED=1 (an issue that adds columns or rows), a Parquet file that is
# not byte-identical is compared by benches/contract_columns.py instead: every old column
# and row must hold the same values (needs pyarrow). Takes about
# two minutes on two cores (the halving search dominates).
set -euo pipefail
old="$1"; new="$2"
cd "$(dirname "$0")/.."
work="${3:-$(mktemp -d)}"
mkdir -p "$work"
fly() { # bin tag
  local bin="$1" d="$work/$2"
  rm -rf "$d"; mkdir -p "$d"
  "$bin" run campaigns/ci_smoke.yaml --out "$d/ci_smoke" --quiet --no-plots >/dev/null || [ $? -eq 1 ]
  "$bin" run campaigns/robustness.yaml --runs "${RUNS:-200}" --out "$d/robustness" --quiet --no-plots >/dev/null || [ $? -eq 1 ]
  "$bin" run campaigns/flight_hardware.yaml --runs 100 --out "$d/flight_hardware" --quiet --no-plots >/dev/null || [ $? -eq 1 ]
  "$bin" tune campaigns/tune_aft_halving.yaml --out "$d/tune_aft_halving" --quiet --no-plots >/dev/null
  "$bin" sim campaigns/paper_case1.yaml --out "$d/paper_case1" --no-plots >/dev/null
  "$bin" sim campaigns/paper_case2.yaml --out "$d/paper_case2" --no-plots >/dev/null
}
t0=$(date +%s.%N); fly "$old" old; t1=$(date +%s.%N); fly "$new" new; t2=$(date +%s.%N)
python3 -c "import sys; a, b = float(sys.argv[2]) - float(sys.argv[1]), float(sys.argv[3]) - float(sys.argv[2]); print(f'wall: old {a:.1f} s, new {b:.1f} s, new/old {b / a:.3f} (the same flights, one after the other)')" "$t0" "$t1" "$t2"
status=0
for f in ci_smoke/{runs,summary,paired}.parquet robustness/{runs,summary,paired,traces}.parquet \
         flight_hardware/{runs,summary,paired}.parquet \
         tune_aft_halving/{tune,tune_runs}.parquet tune_aft_halving/best.yaml \
         paper_case1/{runs,trace}.parquet paper_case2/{runs,trace}.parquet; do
  if cmp -s "$work/old/$f" "$work/new/$f"; then
    echo "identical  $f"
  elif [ "${ADDED:-0}" = 1 ] && [[ "$f" == *.parquet ]] \
       && line=$(python3 benches/contract_columns.py "$work/old/$f" "$work/new/$f"); then
    echo "old values $f: $line"
  else
    echo "DIFFERS    $f"; status=1
  fi
done
exit $status
