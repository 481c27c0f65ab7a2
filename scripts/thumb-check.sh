#!/usr/bin/env bash
# No-alloc proof for the policy engine on Cortex-M4F (thumbv7em-none-eabihf).
#
#  (a) builds ramm-core and ramm-weights with `-Zbuild-std=core`: the sysroot cargo builds then holds
#      only `core` and `compiler_builtins`, so any use of `alloc` or `std` (direct or through a
#      dependency) fails to compile;
#  (b) negative control: a throw-away crate with `extern crate alloc;` built the same way must fail
#      with E0463, or the proof in (a) proves nothing;
#  (c) prints one PASS line.
#
# Needs scripts/setup-embedded.sh to have run (Debian rust-src). Target dir: target/thumb.
# Usage: scripts/thumb-check.sh
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck source=scripts/embedded-env.sh
source "$ROOT/scripts/embedded-env.sh"
TARGET_DIR="$ROOT/target/thumb"
JOBS="${CARGO_BUILD_JOBS:-1}"
START=$SECONDS

fail() { printf 'thumb-check: FAIL: %s\n' "$*" >&2; exit 1; }

# --- (a) the real crates --------------------------------------------------------------------------
echo "thumb-check: building ramm-core + ramm-weights for $RAMM_THUMB_TARGET with $RAMM_BUILD_STD"
(cd "$ROOT" && cargo build -j"$JOBS" -p ramm-core -p ramm-weights -p ramm-hal --no-default-features \
    --target "$RAMM_THUMB_TARGET" $RAMM_BUILD_STD --target-dir "$TARGET_DIR") \
    || fail "ramm-core/ramm-weights/ramm-hal do not build for $RAMM_THUMB_TARGET without alloc"

DEPS="$TARGET_DIR/$RAMM_THUMB_TARGET/debug/deps"
ls "$DEPS"/libcore-*.rlib >/dev/null 2>&1 || fail "no libcore built in $DEPS (build-std not in effect?)"
if ls "$DEPS"/liballoc-*.rlib "$DEPS"/libstd-*.rlib >/dev/null 2>&1; then
    fail "alloc or std was built into the sysroot in $DEPS: the proof is void"
fi
for krate in ramm_core ramm_weights ramm_hal; do
    ls "$DEPS"/lib"$krate"-*.rlib >/dev/null 2>&1 || fail "lib$krate rlib missing in $DEPS"
done

# --- (b) negative control -------------------------------------------------------------------------
NEG="$(mktemp -d "${TMPDIR:-/tmp}/ramm-negctl.XXXXXX")"
trap 'rm -rf "$NEG"' EXIT
mkdir -p "$NEG/src"
cat > "$NEG/Cargo.toml" <<'EOF'
[package]
name = "ramm-negative-control"
version = "0.0.0"
edition = "2024"
publish = false

[lib]
path = "src/lib.rs"

[workspace]
EOF
cat > "$NEG/src/lib.rs" <<'EOF'
//! Must NOT build with -Zbuild-std=core: there is no `alloc` in that sysroot.
#![no_std]
extern crate alloc;
pub fn boxed() -> alloc::boxed::Box<u32> { alloc::boxed::Box::new(7) }
EOF
cp "$ROOT/rust-toolchain.toml" "$NEG/"
echo "thumb-check: negative control (extern crate alloc) must fail with E0463"
set +e
(cd "$NEG" && cargo build -j"$JOBS" --target "$RAMM_THUMB_TARGET" $RAMM_BUILD_STD \
    --target-dir "$TARGET_DIR" --color never) > "$NEG/build.log" 2>&1
neg_rc=$?
set -e
if [ "$neg_rc" -eq 0 ]; then
    fail "negative control built: alloc is available, so (a) does not prove no-alloc"
fi
if ! grep -q "error\[E0463\]: can't find crate for \`alloc\`" "$NEG/build.log"; then
    cat "$NEG/build.log" >&2
    fail "negative control failed, but not with E0463 for alloc (see log above)"
fi

# --- (c) summary ----------------------------------------------------------------------------------
echo "thumb-check: PASS: ramm-core + ramm-weights + ramm-hal (no_std part) build for $RAMM_THUMB_TARGET against a core-only sysroot" \
    "(no alloc/std); negative control fails with E0463 as required ($((SECONDS - START)) s)"
