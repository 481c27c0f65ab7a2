#!/usr/bin/env bash
# Constant-time evidence for the control step: the instructions executed inside
# `ramm_core::policy::Policy::step` (counted by callgrind) must be identical for different inputs
# — reference, all zeros, ±1e30, random values, NaN, and the observations of a recorded
# deployment episode — for the f32 and the int8 student. Prints the count per step of each: the
# worst case over these inputs is that count. A count below MIN_PER_STEP means the callgrind
# toggle matched no step (a renamed function counts 0 everywhere, which would read as
# "identical"): that fails too, and RAMM_CT_TOGGLE (default '*Policy*step*') lets the test
# command check that a toggle matching nothing is refused.
set -euo pipefail
cd "$(dirname "$0")/.."
command -v valgrind >/dev/null || { echo "constant-time: valgrind missing (apt-get install valgrind)" >&2; exit 1; }
cargo build --release -q -p ramm
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
steps=5
# The smallest step here is well above this (f32 ~466 k, int8 ~674 k instructions per step).
MIN_PER_STEP=100000
TOGGLE="${RAMM_CT_TOGGLE:-*Policy*step*}"
target/release/ramm bench ir --save-frames "$out/frames.f32" > /dev/null
for format in f32 int8; do
  flag=""; [ "$format" = int8 ] && flag="--int8"
  counts=()
  for input in 0 1 2 3 4 5; do
    valgrind --tool=callgrind --toggle-collect="$TOGGLE" --callgrind-out-file="$out/cg.$input" \
      target/release/ramm bench ir --input "$input" --steps "$steps" $flag --frames "$out/frames.f32" >"$out/log.$input" 2>&1
    c=$(sed -n 's/.*Collected : \([0-9]*\)/\1/p' "$out/log.$input")
    [ -n "$c" ] || { cat "$out/log.$input"; echo "constant-time: no count for $format input $input" >&2; exit 1; }
    if [ "$((c / steps))" -lt "$MIN_PER_STEP" ]; then
      echo "constant-time: FAIL — $format input $input: $((c / steps)) instructions per step inside '$TOGGLE', fewer than $MIN_PER_STEP: the toggle matched no step" >&2
      exit 1
    fi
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
