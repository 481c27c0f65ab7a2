#!/usr/bin/env bash
# The panic entry points of `core` reachable from the control tick in the firmware, checked
# against a ratchet: firmware/panic-reach.allow lists the (caller -> panic entry) edges known
# today; a new one fails, and one that disappears is reported so the list can shrink.
#
# `firmware/src/bin/tick-reach.rs` puts `ControlLoop::tick` behind a never-inlined symbol,
# `ramm_tick`. This script disassembles that ELF (llvm-objdump), maps every direct branch and
# call (`b`, `bl`, `blx`, `cbz`, conditional branches, by target address) to the function that
# contains its target, walks the call graph from `ramm_tick`, and lists every edge into
# `core::panicking::*`, a bounds/slice/unwrap failure or the panic handler, and every function
# with an indirect call (`blx rN`, `bx rN` other than a return), which a static walk cannot
# follow. It then runs the same walk from the negative control `panic-check`'s entry, which must
# reach a panic.
# Needs the firmware built (scripts/firmware.sh builds it) and llvm-objdump (Debian llvm-14,
# installed by scripts/setup-embedded.sh). Usage: scripts/panic-reach.sh
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
ELF_DIR="$ROOT/firmware/target/thumbv7em-none-eabihf/release"
OBJDUMP="$(command -v llvm-objdump-14 || command -v llvm-objdump || true)"
fail() { printf 'panic-reach: FAIL: %s\n' "$*" >&2; exit 1; }
[ -n "$OBJDUMP" ] || fail "llvm-objdump not found (apt-get install llvm-14; scripts/setup-embedded.sh does)"
for b in tick-reach panic-check; do [ -f "$ELF_DIR/$b" ] || fail "$ELF_DIR/$b not built (scripts/firmware.sh)"; done

walk() { # elf root -> prints the report; exit 0 when no panic or indirect call is reachable
    "$OBJDUMP" -d --no-show-raw-insn --demangle "$1" | python3 -c '
import bisect, re, sys
root = sys.argv[1]
head = re.compile(r"^([0-9a-f]+) <(.*)>:$")
insn = re.compile(r"^\s*([0-9a-f]+):\s+(\S+)\s*(.*)$")
branch = re.compile(r"^(b|bl|blx|cbz|cbnz|b[a-z]{2})(\.w|\.n)?$")
starts, names, edges, indirect = [], [], {}, {}
cur = None
for line in sys.stdin:
    m = head.match(line.rstrip("\n"))
    if m:
        if m.group(2).startswith("$"):
            continue  # an ARM mapping symbol inside the current function
        cur = m.group(2)
        starts.append(int(m.group(1), 16)); names.append(cur)
        edges.setdefault(cur, set()); indirect.setdefault(cur, 0)
        continue
    m = insn.match(line)
    if not m or cur is None:
        continue
    op, args = m.group(2), m.group(3)
    if branch.match(op):
        t = re.search(r"0x([0-9a-f]+)", args)
        if t:
            edges[cur].add(int(t.group(1), 16))
        elif re.match(r"(r\d+|ip)\b", args) and op in ("blx", "bx"):
            indirect[cur] += 1
    elif op in ("blx", "bx") and not args.startswith("lr"):
        indirect[cur] += 1
def owner(addr):
    i = bisect.bisect_right(starts, addr) - 1
    return names[i] if i >= 0 else None
graph = {f: {owner(a) for a in ts} - {f, None} for f, ts in edges.items()}
if root not in graph:
    print(f"root {root} not found"); sys.exit(2)
seen, stack, parent = {root}, [root], {}
while stack:
    f = stack.pop()
    for g in graph.get(f, ()):
        if g not in seen:
            seen.add(g); parent[g] = f; stack.append(g)
panic = re.compile(r"panicking|panic_bounds_check|slice_index|len_mismatch|unwrap_failed|expect_failed|panic_fmt|assert_failed|panic_const|rust_begin_unwind|panic_handler")
bad = sorted(f for f in seen if panic.search(f))
ind = sorted(f for f in seen if indirect.get(f))
print(f"{len(seen)} functions reachable from {root}; panic entry points among them: {len(bad)}; with indirect calls: {len(ind)}")
for b in bad:
    for f in sorted(seen):
        if b in graph.get(f, ()) and not panic.search(f):
            print(f"edge {f} -> {b}")
for f in ind:
    print(f"indirect {f}")
sys.exit(1 if bad or ind else 0)
' "$2"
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
