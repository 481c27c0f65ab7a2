#!/usr/bin/env bash
# Builds the Cortex-M firmware (firmware/, release) and runs it under QEMU:
#   - policy-step on mps2-an386 (Cortex-M4F) and mps2-an500 (Cortex-M7), the same ELF: exit code 0
#     and its golden lines equal tests/golden/nav-student-cpu.actions (the host-side trace);
#   - policy-step-int8 likewise with the int8 student and tests/golden/nav-student-cpu-int8.actions;
#   - paper-int8-step: the paper profile (1.73 M parameters) in int8 — untrained weights quantised
#     here — must run and fit the same budgets (its f32 weights alone are 6.9 MB);
#   - rtic-control (RTIC 2, 30 Hz control task) on mps2-an386: exit code 0, >= 10 ticks, and its
#     raw policy actions equal the same golden lines;
#   - constant-time on both machines: Policy::step on the six inputs of scripts/constant-time.sh
#     (reference, zeros, +-1e30, random, NaN, a recorded episode), f32 and int8: every step of
#     every input must take the same Thumb instruction count;
#   - an instruction budget per tick for each policy-step binary (BUDGET_IPS);
#   - the panic entry points reachable from ControlLoop::tick in the ELF (scripts/panic-reach.sh)
#     against the ratchet firmware/panic-reach.allow;
#   - hal-loop on mps2-an386: the student inside the HAL (Session, Cycle, Safety, HsrCan over the
#     interrupt-fed QueuedLink) against the simulated HSR node and an operator on the virtual bus
#     (start, beta, lost depth and states, goal lapse, an overrun's latched stop, the operator's
#     reset); its own checks must pass (exit code 0 and "hal-loop: PASS");
#   - hal-faults on both machines: the fault cases of hal/tests/vbus_faults.rs (the same source,
#     hal/tests/vbus_faults/cases.rs) on the Cortex-M, every one passing;
#   - panic-check (negative control): a panic must make QEMU exit non-zero;
#   - image-check (negative control): a manifest that does not describe the blob in flash is
#     refused before the policy steps (the RTIC app loads through the same check).
# Prints instructions per step and flash/RAM use per machine, and fails when a build, a run, the
# golden comparison or the budget (flash <= 2 MiB, RAM <= 512 KiB) fails.
# Outputs: target/firmware/<machine>.out (and rtic-<machine>.out).
#
# Needs scripts/setup-embedded.sh to have run. Usage: scripts/firmware.sh
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck source=scripts/embedded-env.sh
source "$ROOT/scripts/embedded-env.sh"
FW="$ROOT/firmware"
OUT="$ROOT/target/firmware"
GOLDEN="${RAMM_FIRMWARE_GOLDEN:-$ROOT/tests/golden/nav-student-cpu.actions}"  # override: testing the check
GOLDEN_INT8="$ROOT/tests/golden/nav-student-cpu-int8.actions"
ELF_DIR="$FW/target/$RAMM_THUMB_TARGET/release"
JOBS="${CARGO_BUILD_JOBS:-1}"
TIMEOUT="${RAMM_QEMU_TIMEOUT:-120}"   # seconds per QEMU run (a run takes well under 1 s)
BUDGET_FLASH=$((2 * 1024 * 1024))
BUDGET_RAM=$((512 * 1024))
# Instructions per control tick (the worst of the golden trace's ticks), ~5 % above what each
# binary takes (firmware/README.md): a change that makes the tick slower fails here until the
# budget is raised on purpose, with the reason in the commit.
declare -A BUDGET_IPS=([policy-step]=3600000 [policy-step-int8]=3280000 [paper-int8-step]=18900000)
RTIC_TICKS=10
MACHINES=("mps2-an386 cortex-m4" "mps2-an500 cortex-m7")
START=$SECONDS

fail() { printf 'firmware: FAIL: %s\n' "$*" >&2; exit 1; }
mkdir -p "$OUT"

# --- dependency versions: the firmware must build ramm-core against what the host tests use ----
"$ROOT/scripts/lock-check.sh" firmware/Cargo.lock || fail "firmware/Cargo.lock (above)"

# --- the paper-profile int8 blob (no trained paper student exists: untrained weights, quantised
# on episodes the shipped student drives; it shows the size and the work, not a policy) ----------
PAPER="$OUT/paper"
(cd "$ROOT" && cargo build --release -q -p ramm \
    && target/release/ramm export untrained --arch nav-student-paper --out "$PAPER" --force > /dev/null \
    && target/release/ramm export int8 --weights "$PAPER/nav-student-paper.rmw" \
        --episodes 8 --check-episodes 2 --out "$PAPER" --force > "$PAPER/export.log") \
    || fail "could not make the paper-profile int8 blob (log: $PAPER/export.log)"
export RAMM_PAPER_INT8_BLOB="$PAPER/nav-student-paper-int8.rmw"
# The recorded deployment episode of scripts/constant-time.sh, built into `constant-time`.
(cd "$ROOT" && target/release/ramm bench ir --save-frames "$OUT/ct-frames.f32" > /dev/null) \
    || fail "could not record the episode for constant-time"
export RAMM_CT_FRAMES="$OUT/ct-frames.f32"

# --- build --------------------------------------------------------------------------------------
echo "firmware: building (release, $RAMM_THUMB_TARGET, $RAMM_BUILD_STD)"
(cd "$FW" && cargo build -j"$JOBS" --release --bins) || fail "firmware build failed"
RTIC_ELF="$ELF_DIR/rtic-control"

# --- sizes from the ELF (readelf, from binutils) ------------------------------------------------
# Allocated sections: below 0x2000_0000 they are flash (text = vector table + code; rodata holds
# the weights); at 0x2000_0000 and above RAM (.data, loaded from flash too; .bss + .uninit).
# flash = text + rodata + data; RAM = data + bss + the measured stack high-water mark.
sizes() {
    readelf -S --wide "$1" | sed -n 's/^ *\[ *[0-9]*\] //p' | awk '
        function hex(s,   i, n) {
            n = 0; s = tolower(s)
            for (i = 1; i <= length(s); i++) n = n * 16 + index("0123456789abcdef", substr(s, i, 1)) - 1
            return n
        }
        $7 ~ /A/ {
            addr = hex($3); size = hex($5)
            if (addr >= hex("20000000")) { if ($2 == "NOBITS") bss += size; else data += size }
            else if ($1 == ".rodata") rodata += size
            else text += size   # .vector_table, .text, stubs
        }
        END { printf "%d %d %d %d\n", text, rodata, data, bss }'
}
pct() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.1f", 100 * a / b }'; }

qemu() { # machine cpu elf out [icount options]
    local rc=0
    timeout "$TIMEOUT" qemu-system-arm -cpu "$2" -machine "$1" -nographic \
        -semihosting-config enable=on,target=native -icount "${5:-shift=0}" -kernel "$3" \
        > "$4" 2> "${4%.out}.err" </dev/null || rc=$?
    return "$rc"
}

# --- policy-step (f32), policy-step-int8 and paper-int8-step on both machines ------------------
# The paper profile has no golden trace ("-"): it must run and fit the same budgets.
summary=()
[ -x "$ELF_DIR/panic-check" ] || fail "panic-check was not built"
[ -x "$ELF_DIR/image-check" ] || fail "image-check was not built"
for pair in "policy-step $GOLDEN" "policy-step-int8 $GOLDEN_INT8" "paper-int8-step -"; do
    read -r bin golden <<< "$pair"
    elf="$ELF_DIR/$bin"
    [ "$golden" = - ] || [ -f "$golden" ] \
        || fail "golden file $golden missing (RAMM_BLESS=1 cargo test -p ramm-tests --test golden)"
    read -r text rodata data bss < <(sizes "$elf")
    flash=$((text + rodata + data)); ram_static=$((data + bss))
    for m in "${MACHINES[@]}"; do
        read -r machine cpu <<< "$m"
        out="$OUT/$machine.out"; [ "$bin" = policy-step ] || out="$OUT/$bin-$machine.out"
        rc=0; qemu "$machine" "$cpu" "$elf" "$out" || rc=$?
        [ "$rc" -eq 0 ] || { cat "$out" "${out%.out}.err" >&2; fail "$bin on $machine exited with $rc"; }
        if [ "$golden" != - ] \
            && ! diff -u "$golden" <(grep -E '^step [0-9]+ action ' "$out") > "${out%.out}.diff"; then
            cat "${out%.out}.diff" >&2
            fail "$bin on $machine differs from $golden (diff above, output in $out)"
        fi
        ips="$(sed -n 's/^instructions per step: //p' "$out")"
        stack="$(sed -n 's/^stack high-water: \([0-9]*\) bytes.*/\1/p' "$out")"
        [ -n "$ips" ] && [ -n "$stack" ] || fail "$bin on $machine printed no instruction or stack count"
        worst="${ips##* }"
        [ "$worst" -le "${BUDGET_IPS[$bin]}" ] \
            || fail "$bin on $machine: $worst instructions per tick, over its budget of ${BUDGET_IPS[$bin]}"
        ram=$((ram_static + stack))
        [ "$flash" -le "$BUDGET_FLASH" ] || fail "$bin: flash $flash B over the budget of $BUDGET_FLASH B"
        [ "$ram" -le "$BUDGET_RAM" ] || fail "$bin: RAM $ram B over the budget of $BUDGET_RAM B"
        summary+=("$(printf '%-16s %-11s %-10s %-21s %7d B = %d+%d+%d (%s%% of 2 MiB)   %6d B = %d+%d+%d (%s%% of 512 KiB)' \
            "$bin" "$machine" "$cpu" "$ips" "$flash" "$text" "$rodata" "$data" "$(pct "$flash" "$BUDGET_FLASH")" \
            "$ram" "$data" "$bss" "$stack" "$(pct "$ram" "$BUDGET_RAM")")")
        lines="$(grep -cE '^step [0-9]+ action ' "$out")"
        if [ "$golden" = - ]; then
            echo "firmware: $bin on $machine ($cpu): rc 0, $lines ticks (no golden trace)"
        else
            echo "firmware: $bin on $machine ($cpu): rc 0, $lines golden lines match"
        fi
    done
done

# --- the paper profile without a golden trace: the same bits on every machine, every tick -------
# No trained paper student exists, so there is no host trace to compare with; the int8 path is
# integer arithmetic, so the M4F and the M7 must print the same actions, as many ticks as the
# reference input has, and every action finite.
step_lines() { grep -E '^step [0-9]+ action ' "$1" || true; }
want_ticks="$(step_lines "$GOLDEN_INT8" | wc -l)"
first="$OUT/paper-int8-step-${MACHINES[0]%% *}.out"
for m in "${MACHINES[@]}"; do
    o="$OUT/paper-int8-step-${m%% *}.out"
    got="$(step_lines "$o" | wc -l)"
    [ "$got" -eq "$want_ticks" ] || fail "paper-int8-step: $got ticks in $o, the reference input has $want_ticks"
    diff -u <(step_lines "$first") <(step_lines "$o") > "$OUT/paper-int8-step.diff" \
        || { cat "$OUT/paper-int8-step.diff" >&2; fail "paper-int8-step: $o differs from $first"; }
done
while read -r _ _ _ a0 a1 a2 a3 a4 a5 a6 a7 _; do
    for h in $a0 $a1 $a2 $a3 $a4 $a5 $a6 $a7; do
        [ $((16#$h & 0x7f800000)) -ne $((0x7f800000)) ] || fail "paper-int8-step: non-finite action $h"
    done
done < <(step_lines "$first")
echo "firmware: paper-int8-step: $want_ticks ticks, the same bits on ${#MACHINES[@]} machines, all finite"

# --- RTIC app on the Cortex-M4F ------------------------------------------------------------------
# sleep=off: while the core sleeps in WFI, virtual time jumps to the next timer event instead of
# following the host clock, so the run (and every printed time) is deterministic.
[ -x "$RTIC_ELF" ] || fail "rtic-control was not built"
out="$OUT/rtic-mps2-an386.out"
rc=0; qemu mps2-an386 cortex-m4 "$RTIC_ELF" "$out" "shift=0,sleep=off" || rc=$?
[ "$rc" -eq 0 ] || { cat "$out" "${out%.out}.err" >&2; fail "rtic-control exited with $rc"; }
ticks="$(grep -cE '^tick [0-9]+ ' "$out" || true)"
[ "$ticks" -ge "$RTIC_TICKS" ] || { cat "$out" >&2; fail "rtic-control printed $ticks ticks, wanted >= $RTIC_TICKS"; }
# The task ticks at its real wake-up time (up to a µs after the deadline), and the post-processing
# rate limits use the measured dt, so only the raw policy actions must equal the golden ones bit
# for bit (they depend on the inputs, not on dt).
raw_actions() { sed -E 's/ twist .*//' "$@"; }
if ! diff -u <(raw_actions "$GOLDEN") <(grep -E '^step [0-9]+ action ' "$out" | raw_actions) \
        > "$OUT/rtic-mps2-an386.diff"; then
    cat "$OUT/rtic-mps2-an386.diff" >&2
    fail "rtic-control raw actions differ from $GOLDEN (diff above, output in $out)"
fi
if diff -q "$GOLDEN" <(grep -E '^step [0-9]+ action ' "$out") > /dev/null; then
    rtic_match="raw actions and commands match the golden lines"
else
    rtic_match="raw actions match the golden lines (setpoints differ where the real dt did)"
fi
read -r rtext rrodata rdata rbss < <(sizes "$RTIC_ELF")
echo "firmware: rtic-control on mps2-an386 (cortex-m4): rc 0, $ticks ticks at 30 Hz, $rtic_match"
echo "firmware:   $(grep -E '^rtic: [0-9]+ ticks' "$out")"
echo "firmware:   $(grep -E '^tick ' "$out" | tail -n1)"
echo "firmware:   rtic-control flash $((rtext + rrodata + rdata)) B, static RAM $((rdata + rbss)) B (+ stack)"

# --- constant time on the MCU: the six inputs of scripts/constant-time.sh, f32 and int8 -------
# Every step of every input must take the same number of Thumb instructions, per format.
CT_ELF="$ELF_DIR/constant-time"
[ -x "$CT_ELF" ] || fail "constant-time was not built"
for m in "${MACHINES[@]}"; do
    read -r machine cpu <<< "$m"
    out="$OUT/constant-time-$machine.out"
    # shift=8: 256 ns an instruction, 6.4 SysTick counts: counts exact to the instruction.
    rc=0; qemu "$machine" "$cpu" "$CT_ELF" "$out" "shift=8" || rc=$?
    [ "$rc" -eq 0 ] || { cat "$out" "${out%.out}.err" >&2; fail "constant-time on $machine exited with $rc"; }
    for format in f32 int8; do
        line_re="^ct $format input [0-5] step [0-9]+ instructions [0-9]+ layers( [0-9]+){16}\$"
        n="$(grep -cE "$line_re" "$out" || true)"
        [ "$n" -eq 18 ] || { cat "$out" >&2; fail "constant-time on $machine: $n $format steps, wanted 6 inputs x 3"; }
        # The step's count and each layer's, the same for every step of every input.
        counts="$(grep -E "$line_re" "$out" | sed -E 's/^.* instructions //' | sort -u)"
        if [ "$(wc -l <<< "$counts")" -ne 1 ]; then
            grep "^ct $format " "$out" >&2
            fail "constant-time on $machine: $format instruction counts differ across inputs (above)"
        fi
        echo "firmware: constant-time on $machine ($cpu): $format, 6 inputs x 3 steps: ${counts%% *} instructions per step, all equal, and in each of the 16 layers"
        echo "firmware:   $format layers: ${counts#* layers }"
    done
    echo "firmware:   $(grep '^ct: resolution' "$out")"
done
# Negative control: at shift=0 a SysTick count is 40 instructions, and the binary must refuse.
out="$OUT/constant-time-shift0.out"
rc=0; qemu mps2-an386 cortex-m4 "$CT_ELF" "$out" "shift=0" || rc=$?
[ "$rc" -ne 0 ] && grep -q 'does not resolve single instructions' "$out" \
    || { cat "$out" >&2; fail "constant-time ran at shift=0 without refusing its 40-instruction resolution"; }
echo "firmware: constant-time (negative control): refuses a counter that does not resolve single instructions"

# --- panics reachable from the control tick (a ratchet, firmware/panic-reach.allow) ------------
"$ROOT/scripts/panic-reach.sh" | sed 's/^/firmware: /' || fail "panic-reach (above)"

# --- the HAL on the MCU: Session/Cycle/Safety/HsrCan over the interrupt-fed QueuedLink -----------
# Its checks run on the MCU (operator start, beta and its change, lost states, goal lapse, a
# receive overrun latching a stop, the operator's reset clearing it, telemetry); any failing prints FAIL and exits non-zero.
HAL_ELF="$ELF_DIR/hal-loop"
[ -x "$HAL_ELF" ] || fail "hal-loop was not built"
out="$OUT/hal-loop-mps2-an386.out"
rc=0; qemu mps2-an386 cortex-m4 "$HAL_ELF" "$out" "shift=0,sleep=off" || rc=$?
[ "$rc" -eq 0 ] || { cat "$out" "${out%.out}.err" >&2; fail "hal-loop exited with $rc"; }
grep -q '^hal-loop: PASS' "$out" && ! grep -q 'FAIL' "$out" \
    || { cat "$out" >&2; fail "hal-loop exited 0 without passing its checks"; }
read -r htext hrodata hdata hbss < <(sizes "$HAL_ELF")
echo "firmware: hal-loop on mps2-an386 (cortex-m4): $(grep -c '^hal-loop: ok ' "$out") checks passed"
grep -E '^hal-loop: (policy ticks|rx queue|telemetry|depth link|PASS)' "$out" | sed 's/^/firmware:   /'
echo "firmware:   hal-loop flash $((htext + hrodata + hdata)) B, static RAM $((hdata + hbss)) B (+ stack)"

# --- the HAL's fault cases on the MCU: hal/tests/vbus_faults/cases.rs, the host tests' source ---
# Every case must print its line and the run its count; a failed assertion panics (non-zero exit).
FAULT_ELF="$ELF_DIR/hal-faults"
[ -x "$FAULT_ELF" ] || fail "hal-faults was not built"
cases="$(sed -n 's/^pub const ALL: \[(&str, fn()); \([0-9]*\)\] = \[$/\1/p' "$ROOT/hal/tests/vbus_faults/cases.rs")"
[ -n "$cases" ] && [ "$cases" -gt 0 ] || fail "no case count in hal/tests/vbus_faults/cases.rs (pub const ALL: [(&str, fn()); N])"
for m in "mps2-an386 cortex-m4" "mps2-an500 cortex-m7"; do
    read -r machine cpu <<< "$m"
    out="$OUT/hal-faults-$machine.out"
    rc=0; qemu "$machine" "$cpu" "$FAULT_ELF" "$out" "shift=0,sleep=off" || rc=$?
    [ "$rc" -eq 0 ] || { cat "$out" "${out%.out}.err" >&2; fail "hal-faults on $machine exited with $rc"; }
    ok="$(grep -c '^hal-faults: ok ' "$out" || true)"
    [ "$ok" -eq "$cases" ] && grep -q "^hal-faults: PASS, $cases cases" "$out" \
        || { cat "$out" >&2; fail "hal-faults on $machine: $ok of $cases cases passed"; }
    echo "firmware: hal-faults on $machine ($cpu): $ok of $cases fault cases of hal/tests/vbus_faults passed"
done

# --- negative control: a panic must fail the run -------------------------------------------------
out="$OUT/panic-check.out"
rc=0; qemu mps2-an386 cortex-m4 "$ELF_DIR/panic-check" "$out" || rc=$?
[ "$rc" -ne 0 ] || fail "panic-check exited 0: a panicking firmware would pass unnoticed"
grep -q "deliberate panic" "$out" || { cat "$out" >&2; fail "panic-check exited $rc without its panic message"; }
echo "firmware: panic-check (negative control): exits $rc on panic, as required"

# --- negative control: a manifest that does not describe the blob stops the firmware ------------
out="$OUT/image-check.out"
rc=0; qemu mps2-an386 cortex-m4 "$ELF_DIR/image-check" "$out" || rc=$?
[ "$rc" -ne 0 ] || { cat "$out" >&2; fail "image-check exited 0: a mismatched weights image was not refused"; }
grep -q "own manifest accepted" "$out" && grep -q "image-check: refused: " "$out" \
    || { cat "$out" >&2; fail "image-check exited $rc without accepting its own manifest and refusing the other"; }
echo "firmware: image-check (negative control): $(grep -o 'refused: .*' "$out"), exits $rc"

echo "firmware: binary, machine, cpu, instructions/step (min .. max), flash = text+rodata+data, RAM = data+bss+stack"
for s in "${summary[@]}"; do echo "firmware: $s"; done
echo "firmware: PASS ($((SECONDS - START)) s)"
