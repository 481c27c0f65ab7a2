#!/usr/bin/env bash
# Builds the STM32H743 board firmware (firmware/board-h743, release, thumbv7em-none-eabihf) and
# checks the ELF without a board:
#   - its Cargo.lock agrees with the root one on ramm-core's dependencies (scripts/lock-check.sh);
#   - every allocated section lies in the memory region meant for it (memory.x): code, rodata and
#     the weights in flash; .data/.bss/.uninit and the stack in DTCM; .axisram in AXI SRAM;
#     .ethram (the Ethernet DMA ring, non-cacheable by the MPU) in the last 32 KiB of AXI SRAM;
#   - the policy's buffers, the depth frame and the depth link's receive buffer (statics MEMORY,
#     SCRATCH, OBS, DEPTH, CAMERA) are in AXI SRAM, not DTCM, and the DMA ring (RING) in ETHRAM;
#   - a static bound on the stack (scripts/callgraph.py stack: LLVM's frame sizes from
#     `.stack_sizes`, the call graph from the disassembly, the indirect calls' targets from
#     firmware/board-h743/stack.indirect; the reset handler's deepest chain plus every other
#     handler's, nested once each), and that the walk reaches the policy step;
#   - each region's use stays in its budget: flash <= 2 MiB, DTCM statics + the stack bound
#     <= 128 KiB, AXI SRAM <= 480 KiB, ETHRAM <= 32 KiB;
#   - the FDCAN1 line 0/1, TIM2 and ETH handlers are linked, each at an address of its own (an
#     unbound vector, TIM3, is the negative control: it must be the default handler).
# Nothing here runs the firmware: see firmware/README.md for flashing it.
# Needs scripts/setup-embedded.sh to have run. Usage: scripts/board-check.sh
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck source=scripts/embedded-env.sh
source "$ROOT/scripts/embedded-env.sh"
BOARD="$ROOT/firmware/board-h743"
ELF="$BOARD/target/$RAMM_THUMB_TARGET/release/ramm-board-h743"
JOBS="${CARGO_BUILD_JOBS:-2}"
START=$SECONDS

fail() { printf 'board-check: FAIL: %s\n' "$*" >&2; exit 1; }

"$ROOT/scripts/lock-check.sh" firmware/board-h743/Cargo.lock || fail "firmware/board-h743/Cargo.lock (above)"

# The start-up profile's sixth input: the first 3 observations of the recorded deployment episode
# that scripts/constant-time.sh uses, built into the image (build.rs reads RAMM_CT_FRAMES).
FRAMES="$ROOT/target/board-h743/ct-frames.f32"
mkdir -p "$(dirname "$FRAMES")"
(cd "$ROOT" && cargo build --release -q -p ramm \
    && target/release/ramm bench ir --save-frames "$FRAMES.new" --steps 3 > /dev/null) \
    || fail "could not record the episode for the start-up profile"
# Replaced only when it changed: the board's build script reruns (a full LTO build) on a new file.
cmp -s "$FRAMES.new" "$FRAMES" 2>/dev/null && rm "$FRAMES.new" || mv "$FRAMES.new" "$FRAMES"
export RAMM_CT_FRAMES="$FRAMES"

echo "board-check: building (release, $RAMM_THUMB_TARGET, cortex-m7, $RAMM_BUILD_STD)"
(cd "$BOARD" && cargo build -j"$JOBS" --release --locked) || fail "board build failed"
[ -f "$ELF" ] || fail "no ELF at $ELF"

# The recorded episode is in the image, whole, in flash.
read -r rec_at rec_size < <(nm -S --defined-only "$ELF" \
    | awk '$4 == "RAMM_RECORDED_EPISODE" { print $1, $2 }') || true
[ -n "${rec_size:-}" ] || fail "no RAMM_RECORDED_EPISODE in the ELF"
(( 16#$rec_size == $(stat -c %s "$FRAMES") && 16#$rec_size > 0 )) \
    || fail "RAMM_RECORDED_EPISODE is $((16#$rec_size)) B, the recorded episode $(stat -c %s "$FRAMES") B"
(( 16#$rec_at >= 0x08000000 && 16#$rec_at < 0x08200000 )) \
    || fail "RAMM_RECORDED_EPISODE at 0x$rec_at is not in flash"
echo "board-check: the recorded episode (3 observations, $((16#$rec_size)) B) is in flash at 0x$rec_at"

# name start size, for each allocated section (flag A)
sections="$(readelf -S --wide "$ELF" | sed -n 's/^ *\[ *[0-9]*\] //p' \
    | awk '$1 !~ /^\./ { next } { flags = $7; if (flags ~ /A/) print $1, $3, $5 }')"
[ -n "$sections" ] || fail "readelf found no allocated sections"

# region name, origin, length (from memory.x)
region_of() { # address (hex) -> region name
    local a=$((16#$1))
    if   (( a >= 0x08000000 && a < 0x08200000 )); then echo FLASH
    elif (( a >= 0x20000000 && a < 0x20020000 )); then echo DTCM
    elif (( a >= 0x24000000 && a < 0x24078000 )); then echo AXISRAM
    elif (( a >= 0x24078000 && a < 0x24080000 )); then echo ETHRAM
    elif (( a >= 0x30000000 && a < 0x30048000 )); then echo SRAM123
    elif (( a >= 0x38000000 && a < 0x38010000 )); then echo SRAM4
    else echo NONE; fi
}
want_region() { # section -> region
    case "$1" in
        .vector_table|.text|.rodata|.gnu.sgstubs) echo FLASH ;;
        .data|.bss|.uninit) echo DTCM ;;
        .axisram) echo AXISRAM ;;
        .ethram) echo ETHRAM ;;
        *) echo UNKNOWN ;;
    esac
}
flash=0; dtcm=0; axi=0; eth=0
while read -r name start size; do
    bytes=$((16#$size))
    [ "$bytes" -gt 0 ] || continue
    got="$(region_of "$start")"; want="$(want_region "$name")"
    [ "$want" != UNKNOWN ] || fail "section $name at 0x$start is not planned for (memory.x, this script)"
    [ "$got" = "$want" ] || fail "section $name at 0x$start is in $got, meant for $want"
    end=$(( 16#$start + bytes - 1 ))
    [ "$(region_of "$(printf '%x' "$end")")" = "$want" ] || fail "section $name runs out of $want"
    case "$want" in
        FLASH) flash=$((flash + bytes)) ;;
        DTCM) dtcm=$((dtcm + bytes)) ;;
        AXISRAM) axi=$((axi + bytes)) ;;
        ETHRAM) eth=$((eth + bytes)) ;;
    esac
    printf 'board-check:   %-14s 0x%s %8d B  %s\n' "$name" "$start" "$bytes" "$got"
done <<< "$sections"
# .data is stored in flash too (its load image).
data=$(awk '$1 == ".data" { print $3 }' <<< "$sections"); flash=$((flash + 16#${data:-0}))

syms="$(nm -C "$ELF")"
for pair in MEMORY:AXISRAM SCRATCH:AXISRAM OBS:AXISRAM DEPTH:AXISRAM CAMERA:AXISRAM RING:ETHRAM; do
    s="${pair%%:*}"; want="${pair##*:}"
    addr="$(awk -v s="ramm_board_h743::app::$s" '$3 == s { print $1 }' <<< "$syms")"
    [ -n "$addr" ] || fail "static $s not found in the ELF"
    [ "$(region_of "$addr")" = "$want" ] || fail "static $s at 0x$addr is not in $want"
done
# device.x PROVIDEs every vector as the default handler, so a name alone proves nothing: each
# handler must be at an address of its own.
default="$(awk '$3 == "DefaultHandler_" { print $1 }' <<< "$syms")"
[ -n "$default" ] || fail "no DefaultHandler_ in the ELF"
for h in FDCAN1_IT0 FDCAN1_IT1 TIM2 ETH; do
    addr="$(awk -v h="$h" '$3 == h { print $1 }' <<< "$syms")"
    [ -n "$addr" ] || fail "no $h handler is linked"
    [ "$addr" != "$default" ] || fail "$h is the default handler: nothing is bound to it"
done
# The negative control of that rule: an unbound vector reads as the default handler.
[ "$(awk '$3 == "TIM3" { print $1 }' <<< "$syms")" = "$default" ] \
    || fail "TIM3 (unbound) is not at DefaultHandler_: the handler check cannot tell"

# The stack: cortex-m-rt starts it at the top of DTCM, growing down towards the statics.
stack_walk() { # indirect-map -> the report; fails as callgraph.py does
    (cd "$ROOT" && python3 scripts/callgraph.py stack "$ELF" --mcpu cortex-m7 --indirect "$1" \
        --require 'ramm_core::policy::Policy>::step' --limit $((128 * 1024 - dtcm)))
}
report="$(stack_walk firmware/board-h743/stack.indirect)" \
    || { printf '%s\n' "$report" >&2; fail "stack bound (above)"; }
# Negative control: without the map, the walk must refuse the image's indirect calls.
if stack_walk /dev/null > /dev/null; then
    fail "the stack walk passed without the indirect-call map: it does not see indirect calls"
fi
printf 'board-check: %s\n' "${report//$'\n'/$'\n'board-check: }"
STACK_BOUND="$(sed -n 's/^stack: bound \([0-9]*\) B.*/\1/p' <<< "$report")"
[ -n "$STACK_BOUND" ] || fail "no stack bound in the report"

pct() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.1f", 100 * a / b }'; }
(( flash <= 2 * 1024 * 1024 )) || fail "flash $flash B over 2 MiB"
(( dtcm + STACK_BOUND <= 128 * 1024 )) || fail "DTCM statics $dtcm B + $STACK_BOUND B of stack over 128 KiB"
(( axi <= 480 * 1024 )) || fail "AXI SRAM $axi B over its 480 KiB"
(( eth <= 32 * 1024 )) || fail "the Ethernet DMA's $eth B over its 32 KiB"
echo "board-check: flash $flash B ($(pct "$flash" $((2 * 1024 * 1024)))% of 2 MiB)," \
     "DTCM $dtcm B + $STACK_BOUND B stack bound ($(pct $((dtcm + STACK_BOUND)) $((128 * 1024)))% of 128 KiB)," \
     "AXI SRAM $axi B ($(pct "$axi" $((480 * 1024)))% of 480 KiB), Ethernet DMA $eth B ($(pct "$eth" $((32 * 1024)))% of 32 KiB, non-cacheable)"
echo "board-check: policy and depth buffers in AXI SRAM, the DMA ring in the non-cacheable region; FDCAN1, TIM2 and ETH handlers linked"
echo "board-check: PASS ($((SECONDS - START)) s)"
