#!/usr/bin/env bash
# Print criterion's mean estimates (ms) of the benchmarks last run, from the target dir.
set -euo pipefail
dir="${CARGO_TARGET_DIR:-target}/criterion"
find "$dir" -path '*/new/estimates.json' | sort | while read -r f; do
  name="${f#"$dir"/}"; name="${name%/new/estimates.json}"
  python3 -c "import json,sys; e=json.load(open(sys.argv[1])); print(f\"{sys.argv[2]:40s} {e['mean']['point_estimate']/1e6:10.3f} ms\")" "$f" "$name"
done
