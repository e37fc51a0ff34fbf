#!/usr/bin/env bash
# Print criterion's mean estimate of every benchmark in the target directory's
# criterion/ folder (the last run of each), in ns, µs, ms or s.
#   CARGO_TARGET_DIR="$HOME/.cache/prox-mc-target" bash benches/estimates.sh
set -euo pipefail
dir="${CARGO_TARGET_DIR:-target}/criterion"
find "$dir" -path '*/new/estimates.json' | sort | while read -r f; do
  name="${f#"$dir"/}"; name="${name%/new/estimates.json}"
  python3 - "$f" "$name" <<'PY'
import json, sys
ns = json.load(open(sys.argv[1]))["mean"]["point_estimate"]
for unit, scale in (("s", 1e9), ("ms", 1e6), ("µs", 1e3), ("ns", 1.0)):
    if ns >= scale or unit == "ns":
        print(f"{sys.argv[2]:40s} {ns / scale:10.3f} {unit}")
        break
PY
done
