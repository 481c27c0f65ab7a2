#!/usr/bin/env bash
# The panic entry points of `core` reachable from the control tick in the firmware, checked
# against a ratchet: firmware/panic-reach.allow lists the (caller -> panic entry) edges known
# today; a new one fails, and one that disappears is reported so the list can shrink.
#
# `firmware/src/bin/tick-reach.rs` puts `ControlLoop::tick` behind a never-inlined symbol,
# `ramm_tick`; `firmware/src/bin/hal-loop.rs` puts the whole tick on the MCU (the HAL's
# `Session::tick` with `ControlLoop::tick` as its policy) behind `ramm_session_tick`. `scripts/callgraph.py reach` disassembles that ELF (llvm-objdump), maps every
# direct branch and call (`b`, `bl`, `blx`, `cbz`, conditional branches, by target address) to
# the function that contains its target, walks the call graph from `ramm_tick`, and lists every
# edge into `core::panicking::*`, a bounds/slice/unwrap failure or the panic handler, and every
# function with an indirect call (`blx rN`, `bx rN` other than a return), which a static walk
# cannot follow. Both walks must reach `Policy::step`. It then runs the same walk from the
# negative control `panic-check`'s entry,
# which must reach a panic.
# Needs the firmware built (scripts/firmware.sh builds it) and llvm-objdump (Debian llvm-14,
# installed by scripts/setup-embedded.sh). Usage: scripts/panic-reach.sh
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
ELF_DIR="$ROOT/firmware/target/thumbv7em-none-eabihf/release"
fail() { printf 'panic-reach: FAIL: %s\n' "$*" >&2; exit 1; }
for b in tick-reach hal-loop panic-check; do [ -f "$ELF_DIR/$b" ] || fail "$ELF_DIR/$b not built (scripts/firmware.sh)"; done
walk() { # elf root [--require name]... -> prints the report; exit 0 when no panic or indirect
    python3 "$ROOT/scripts/callgraph.py" reach "$@" --mcpu cortex-m4    # call is reachable
}
ALLOW="$ROOT/firmware/panic-reach.allow"
allowed="$(grep -vE '^(#|$)' "$ALLOW" | sort -u || true)"
# The core's tick alone (tick-reach), and the whole tick on the MCU: the HAL's Session::tick with
# the core's tick as its policy (hal-loop's ramm_session_tick).
# Each walk must reach the policy step and, for the session, the HAL's sensing: a root that lost
# its calls (a wrapper that no longer calls the tick) fails instead of passing empty.
for root in "tick-reach ramm_tick" "hal-loop ramm_session_tick Cycle>::sense"; do
    read -r bin sym also <<< "$root"
    req=(--require "Policy>::step"); [ -z "${also:-}" ] || req+=(--require "$also")
    rc=0; report="$(walk "$ELF_DIR/$bin" "$sym" "${req[@]}")" || rc=$?
    [ "$rc" -le 1 ] || { printf '%s\n' "$report" >&2; fail "the walk of $bin did not run"; }
    printf 'panic-reach: %s: %s\n' "$bin" "$(head -n1 <<< "$report")"
    found="$(grep -E '^(edge|indirect) ' <<< "$report" | sort -u || true)"
    new="$(comm -23 <(echo "$found") <(echo "$allowed") | grep -v '^$' || true)"
    gone="$(comm -13 <(echo "$found") <(echo "$allowed") | grep -v '^$' || true)"
    while read -r l; do [ -n "$l" ] && echo "panic-reach:   $l"; done <<< "$found"
    [ -z "$gone" ] || printf 'panic-reach: not reachable from %s (remove from %s if from neither):\n%s\n' \
        "$sym" "${ALLOW#"$ROOT/"}" "$gone"
    [ -z "$new" ] || fail "reachable from $sym and not in ${ALLOW#"$ROOT/"}:
$new"
done
# Negative control: the walk must find the panic of panic-check (its entry calls panic!).
rc=0; report="$(walk "$ELF_DIR/panic-check" main)" || rc=$?
[ "$rc" -eq 1 ] || { printf '%s\n' "$report" >&2; fail "the walk found no panic in panic-check: it cannot see them"; }
printf 'panic-reach: negative control (panic-check from main): %s\n' "$(head -n1 <<< "$report")"
echo "panic-reach: PASS"
