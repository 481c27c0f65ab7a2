#!/usr/bin/env bash
# The panic entry points of `core` reachable from the control tick in the firmware, checked
# against a ratchet: firmware/panic-reach.allow lists the (caller -> panic entry) edges known
# today; a new one fails, and one that disappears is reported so the list can shrink.
#
# `firmware/src/bin/tick-reach.rs` puts `ControlLoop::tick` behind a never-inlined symbol,
# `ramm_tick`. `scripts/callgraph.py reach` disassembles that ELF (llvm-objdump), maps every
# direct branch and call (`b`, `bl`, `blx`, `cbz`, conditional branches, by target address) to
# the function that contains its target, walks the call graph from `ramm_tick`, and lists every
# edge into `core::panicking::*`, a bounds/slice/unwrap failure or the panic handler, and every
# function with an indirect call (`blx rN`, `bx rN` other than a return), which a static walk
# cannot follow. It then runs the same walk from the negative control `panic-check`'s entry,
# which must reach a panic.
# Needs the firmware built (scripts/firmware.sh builds it) and llvm-objdump (Debian llvm-14,
# installed by scripts/setup-embedded.sh). Usage: scripts/panic-reach.sh
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
ELF_DIR="$ROOT/firmware/target/thumbv7em-none-eabihf/release"
fail() { printf 'panic-reach: FAIL: %s\n' "$*" >&2; exit 1; }
for b in tick-reach panic-check; do [ -f "$ELF_DIR/$b" ] || fail "$ELF_DIR/$b not built (scripts/firmware.sh)"; done

walk() { # elf root -> prints the report; exit 0 when no panic or indirect call is reachable
    python3 "$ROOT/scripts/callgraph.py" reach "$1" "$2" --mcpu cortex-m4
}

ALLOW="$ROOT/firmware/panic-reach.allow"
rc=0; report="$(walk "$ELF_DIR/tick-reach" ramm_tick)" || rc=$?
[ "$rc" -le 1 ] || { printf '%s\n' "$report" >&2; fail "the walk did not run"; }
printf 'panic-reach: tick-reach: %s\n' "$(head -n1 <<< "$report")"
found="$(grep -E '^(edge|indirect) ' <<< "$report" | sort -u || true)"
allowed="$(grep -vE '^(#|$)' "$ALLOW" | sort -u || true)"
new="$(comm -23 <(echo "$found") <(echo "$allowed") | grep -v '^$' || true)"
gone="$(comm -13 <(echo "$found") <(echo "$allowed") | grep -v '^$' || true)"
while read -r l; do [ -n "$l" ] && echo "panic-reach:   $l"; done <<< "$found"
[ -z "$gone" ] || printf 'panic-reach: no longer reachable (remove from %s):\n%s\n' "${ALLOW#"$ROOT/"}" "$gone"
[ -z "$new" ] || fail "reachable from ControlLoop::tick and not in ${ALLOW#"$ROOT/"}:
$new"
# Negative control: the walk must find the panic of panic-check (its entry calls panic!).
rc=0; report="$(walk "$ELF_DIR/panic-check" main)" || rc=$?
[ "$rc" -eq 1 ] || { printf '%s\n' "$report" >&2; fail "the walk found no panic in panic-check: it cannot see them"; }
printf 'panic-reach: negative control (panic-check from main): %s\n' "$(head -n1 <<< "$report")"
echo "panic-reach: PASS"
