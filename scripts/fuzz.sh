#!/usr/bin/env bash
# Runs each cargo-fuzz target of core/fuzz for N seconds (default 60) on the nightly toolchain,
# installing cargo-fuzz from crates.io if missing. It passes only when every target ran to its
# time limit: a crash (its input is left in core/fuzz/artifacts/), a build failure, a missing
# target, an out-of-memory, a time-out or a leak — any non-zero exit of cargo fuzz — fails it,
# and so does a run that reports no executed inputs.
# Usage: scripts/fuzz.sh [seconds]      (RAMM_FUZZ_TARGETS="blob manifest can" chooses the targets)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
SECS="${1:-60}"
command -v rustup >/dev/null && rustup toolchain list | grep -q '^nightly' \
    || { echo "fuzz: a nightly toolchain is required (cargo-fuzz needs -Zsanitizer)" >&2; exit 1; }
if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
    echo "fuzz: installing cargo-fuzz"
    cargo install cargo-fuzz --locked -q
fi
cd "$ROOT/core"
python3 fuzz/make_seeds.py >/dev/null
mkdir -p "$ROOT/target/fuzz"
for target in ${RAMM_FUZZ_TARGETS:-blob manifest can}; do
    echo "fuzz: $target for ${SECS}s"
    log="$ROOT/target/fuzz/$target.log"
    rc=0
    cargo +nightly fuzz run "$target" -- -max_total_time="$SECS" >"$log" 2>&1 || rc=$?
    grep -E "^(#[0-9]+.*DONE|Done|==|SUMMARY)" "$log" || true
    if [ "$rc" -ne 0 ]; then
        tail -n 30 "$log" >&2
        echo "fuzz: FAIL: cargo fuzz run $target exited with $rc (log: $log)" >&2
        exit 1
    fi
    if ls fuzz/artifacts/"$target"/crash-* >/dev/null 2>&1; then
        echo "fuzz: FAIL: crash inputs in core/fuzz/artifacts/$target" >&2
        exit 1
    fi
    runs=$(sed -n 's/^Done \([0-9]*\) runs.*/\1/p' "$log" | tail -n 1)
    if [ -z "$runs" ] || [ "$runs" -eq 0 ]; then
        echo "fuzz: FAIL: $target reported no executed inputs (log: $log)" >&2
        exit 1
    fi
    echo "fuzz: $target: $runs inputs"
done
echo "fuzz: PASS"
