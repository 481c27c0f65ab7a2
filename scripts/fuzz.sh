#!/usr/bin/env bash
# Runs each cargo-fuzz target of core/fuzz for N seconds (default 60) on the nightly toolchain,
# installing cargo-fuzz from crates.io if missing. A crash fails the script and leaves its input
# in core/fuzz/artifacts/.
# Usage: scripts/fuzz.sh [seconds]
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
for target in blob manifest; do
    echo "fuzz: $target for ${SECS}s"
    cargo +nightly fuzz run "$target" -- -max_total_time="$SECS" 2>&1 | grep -E "^(#[0-9]+.*DONE|Done|==|SUMMARY)" || true
    # cargo fuzz exits non-zero on a crash; re-check explicitly for artifacts.
    if ls fuzz/artifacts/"$target"/crash-* >/dev/null 2>&1; then
        echo "fuzz: FAIL: crash inputs in core/fuzz/artifacts/$target" >&2
        exit 1
    fi
done
echo "fuzz: PASS"
