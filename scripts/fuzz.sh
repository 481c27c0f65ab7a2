#!/usr/bin/env bash
# Runs each cargo-fuzz target of core/fuzz for N executions (default 1 000 000) on the nightly
# toolchain, installing cargo-fuzz from crates.io if missing. It passes only when every target
# executed its N inputs: a crash (its input is left in core/fuzz/artifacts/), a build failure, a
# missing target, an out-of-memory, a time-out or a leak — any non-zero exit of cargo fuzz —
# fails it, and so does a run that reports fewer than N executed inputs (RAMM_FUZZ_MAX_SECONDS,
# default 1200, caps each target's time; a target too slow for N inputs in it fails).
# Usage: scripts/fuzz.sh [runs]     (RAMM_FUZZ_TARGETS="blob manifest can config" chooses targets)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
RUNS="${1:-1000000}"
MAX_SECONDS="${RAMM_FUZZ_MAX_SECONDS:-1200}"
command -v rustup >/dev/null && rustup toolchain list | grep -q '^nightly' \
    || { echo "fuzz: a nightly toolchain is required (cargo-fuzz needs -Zsanitizer)" >&2; exit 1; }
if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
    echo "fuzz: installing cargo-fuzz"
    cargo install cargo-fuzz --locked -q
fi
cd "$ROOT/core"
python3 fuzz/make_seeds.py >/dev/null
mkdir -p "$ROOT/target/fuzz"
# The parsers of the blob, the manifest and the CAN traffic run under AddressSanitizer (they
# index raw bytes); the config target runs without it: its path is safe Rust over the toml
# crate, and unsanitised it runs 8x faster (3 300 against 425 inputs a second, AMD EPYC), which
# is what makes 10^6 inputs fit the test command.
sanitizer() { case "$1" in config) echo none ;; *) echo address ;; esac; }
for target in ${RAMM_FUZZ_TARGETS:-blob manifest can config}; do
    echo "fuzz: $target for $RUNS inputs (sanitizer: $(sanitizer "$target"))"
    log="$ROOT/target/fuzz/$target.log"
    rc=0
    cargo +nightly fuzz run --sanitizer "$(sanitizer "$target")" "$target" -- \
        -runs="$RUNS" -max_total_time="$MAX_SECONDS" >"$log" 2>&1 || rc=$?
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
    if [ -z "$runs" ] || [ "$runs" -lt "$RUNS" ]; then
        echo "fuzz: FAIL: $target executed ${runs:-no} inputs, fewer than $RUNS (log: $log)" >&2
        exit 1
    fi
    echo "fuzz: $target: $(sed -n 's/^Done \([0-9]* runs in [0-9]* second(s)\).*/\1/p' "$log" | tail -n 1)"
done
echo "fuzz: PASS"
