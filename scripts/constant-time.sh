#!/usr/bin/env bash
# Constant-time evidence for the control step: the instructions executed inside
# `ramm_core::policy::Policy::step` (counted by callgrind) must be identical for different inputs
# — reference, all zeros, ±1e30, random values, NaN, and the observations of a recorded
# deployment episode — for the f32 and the int8 student. Prints the count per step of each: the
# worst case over these inputs is that count.
set -euo pipefail
cd "$(dirname "$0")/.."
command -v valgrind >/dev/null || { echo "constant-time: valgrind missing (apt-get install valgrind)" >&2; exit 1; }
cargo build --release -q -p ramm-sim-host
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
steps=5
target/release/ramm bench ir --save-frames "$out/frames.f32" > /dev/null
for format in f32 int8; do
  flag=""; [ "$format" = int8 ] && flag="--int8"
  counts=()
  for input in 0 1 2 3 4 5; do
    valgrind --tool=callgrind --toggle-collect='*Policy*step*' --callgrind-out-file="$out/cg.$input" \
      target/release/ramm bench ir --input "$input" --steps "$steps" $flag --frames "$out/frames.f32" >"$out/log.$input" 2>&1
    c=$(sed -n 's/.*Collected : \([0-9]*\)/\1/p' "$out/log.$input")
    [ -n "$c" ] || { cat "$out/log.$input"; echo "constant-time: no count for $format input $input" >&2; exit 1; }
    counts+=("$c")
    echo "constant-time: $format input $input: $((c / steps)) instructions per step"
  done
  for c in "${counts[@]}"; do
    if [ "$c" != "${counts[0]}" ]; then
      echo "constant-time: FAIL — $format instruction counts differ across inputs: ${counts[*]}" >&2
      exit 1
    fi
  done
  echo "constant-time: PASS — $format: $((counts[0] / steps)) instructions per step for every input"
done
