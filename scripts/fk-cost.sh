#!/usr/bin/env bash
# What nalgebra would cost the onboard arm kinematics, measured on Cortex-M4F and M7 (QEMU).
#
# Builds firmware/src/bin/fk-cost.rs (feature `fk-compare`: the HAL's hand-written quaternion
# chain `ramm_hal::kinematics::ee_pose` beside the same chain in nalgebra, no_std + libm), runs it
# on mps2-an386 (M4F) and mps2-an500 (M7) with `-icount shift=0`, and prints the instructions
# per call, how far the two results are apart, and the code each one links (the sizes of the
# symbols reachable only from it). A measurement for docs/BENCHMARKS.md, not a test.
#
#   scripts/fk-cost.sh        (after scripts/setup-embedded.sh)
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$ROOT/scripts/embedded-env.sh"
FW="$ROOT/firmware"
ELF="$FW/target/$RAMM_THUMB_TARGET/release/fk-cost"
OUT="$ROOT/target/firmware"
mkdir -p "$OUT"

(cd "$FW" && cargo build -j"${CARGO_BUILD_JOBS:-1}" --release --locked --features fk-compare --bin fk-cost)
for m in "mps2-an386 cortex-m4" "mps2-an500 cortex-m7"; do
    set -- $m
    echo "fk-cost on $1 ($2):"
    timeout 120 qemu-system-arm -cpu "$2" -machine "$1" -nographic \
        -semihosting-config enable=on,target=native -icount shift=0 -kernel "$ELF" </dev/null \
        | sed 's/^/  /'
done

# Code size: both entry points are `#[inline(never)]`, with what LTO inlined into them; the libm
# functions they call stay symbols of their own and are shared.
echo "code (bytes, from the ELF's symbol table):"
nm -C --print-size "$ELF" | python3 -c '
import sys
for line in sys.stdin:
    f = line.split(None, 3)
    if len(f) == 4 and any(k in f[3] for k in ("ee_pose", "sincosf", "sqrtf", "rem_pio2", "__sin", "__cos")):
        print("  %6d  %s" % (int(f[1], 16), f[3].strip()))'
