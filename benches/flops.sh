#!/usr/bin/env bash
# Executed instructions and floating-point arithmetic per run of robustness.yaml, per
# controller, counted by callgrind (reproducible on a noisy machine) and classed by
# mnemonic (benches/flops.py): the numbers of the README's "arithmetic of the throughput
# target". Each controller flies alone, at 4 and at 8 runs (two lane groups of four), and
# the difference per added run cancels start-up and the once-per-campaign work.
#
#   bash benches/flops.sh          # needs valgrind, objdump and python3; about 1 minute
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/prox-mc-target}"
cargo build --locked --quiet
bin="$CARGO_TARGET_DIR/debug/prox-mc"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
for c in aft pd_hinf; do
  other=$([ "$c" = aft ] && echo pd_hinf || echo aft)
  # one controller, no threshold gates (they may name the other controller), and no
  # ensemble traces (their re-flight of the runs would be counted as the campaign's)
  grep -v -e "^  $other:" -e "^  traces:" campaigns/robustness.yaml | sed '/^thresholds:/,$d' > "$work/$c.yaml"
  for n in 4 8; do
    valgrind --tool=callgrind --dump-instr=yes --callgrind-out-file="$work/$c.$n" \
      "$bin" run "$work/$c.yaml" --runs "$n" --out "$work/out-$c-$n" --no-plots --quiet >/dev/null 2>&1
  done
  echo "== $c: per run (40 s at the file's step), one scenario"
  python3 benches/flops.py "$work/$c.4" "$work/$c.8" 4 | sed 's/per pair/per run/'
done
