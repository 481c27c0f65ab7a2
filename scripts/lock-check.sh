#!/usr/bin/env bash
# Fails when a firmware lock file (its own cargo workspace) locks a crate that ramm-core or
# ramm-weights depends on at another version than the root Cargo.lock (libm above all): the
# firmware would then compute differently from the host tests and the golden traces. Crates only
# the firmware or only the host uses may differ.
# Usage: scripts/lock-check.sh <path/to/Cargo.lock relative to the repository root>
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
LOCK="${1:?usage: scripts/lock-check.sh <Cargo.lock>}"
fail() { printf 'lock-check: FAIL: %s\n' "$*" >&2; exit 1; }
[ -f "$ROOT/$LOCK" ] || fail "$LOCK missing"
lock_pairs() { awk '/^name = /{n=$3} /^version = /{print n, $3}' "$1" | tr -d '"' | sort -u; }
# Every target's dependencies (the thumb build's too), with the features the root locks.
tree="$(cd "$ROOT" && cargo tree -p ramm-core -p ramm-weights -e normal --target all --prefix none --locked)" \
    || fail "cannot list ramm-core's dependencies (cargo tree, above)"
core_deps="$(awk '{print $1}' <<< "$tree" | sort -u)"
[ -n "$core_deps" ] || fail "cargo tree listed no dependencies of ramm-core"
mismatch="$(awk 'FILENAME == ARGV[1] { core[$1] = 1; next }
                 FILENAME == ARGV[2] { have[$1 " " $2] = 1; next }
                 ($1 in core) && !(($1 " " $2) in have) { print "  " $1 " " $2 " (root locks another version)" }' \
            <(echo "$core_deps") <(lock_pairs "$ROOT/Cargo.lock") <(lock_pairs "$ROOT/$LOCK"))"
[ -z "$mismatch" ] || fail "$LOCK locks crates of ramm-core at other versions than Cargo.lock:
$mismatch
  align them: cd $(dirname "$LOCK") && cargo update -p <crate> --precise <root version>"
echo "lock-check: $LOCK agrees with Cargo.lock on ramm-core's dependencies"
