# shellcheck shell=bash
# Source this file (`source scripts/embedded-env.sh`) to build for Cortex-M with the pinned stable
# toolchain and Debian's rust-src (installed by scripts/setup-embedded.sh), without rustup targets.
#
# Route chosen: `-Zbuild-std=core` under `RUSTC_BOOTSTRAP=1`, with cargo's source-root hook
# `__CARGO_TESTS_ONLY_SRC_ROOT` pointing at the extracted `library/` directory. Why this one:
#   - it needs nothing outside the repo: no write into the rustup toolchain (shared with others),
#     no `rustup toolchain link` state in ~/.rustup, no copy of the 600 MB toolchain;
#   - it is confined to the processes that source this file; plain host builds are unaffected;
#   - its weak point (an internal cargo hook) is covered by the exact version pin: setup-embedded.sh
#     checks that rust-src and rustc are the same release, and a renamed hook would fail loudly
#     ("can't find crate for core" / "rust-src not found"), never silently.
# RUSTC_BOOTSTRAP=1 also lets crates use `#![feature]`; the host CI build on plain stable (no
# RUSTC_BOOTSTRAP) is what keeps ramm-core stable-only.
#
# Exports: RAMM_ROOT, RAMM_THUMB_TARGET, RAMM_BUILD_STD (cargo flags), RUSTC_BOOTSTRAP,
#          __CARGO_TESTS_ONLY_SRC_ROOT.

RAMM_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export RAMM_ROOT
export RAMM_THUMB_TARGET="thumbv7em-none-eabihf"
export RAMM_BUILD_STD="-Zbuild-std=core"

_ramm_rustc_semver="$(cd "$RAMM_ROOT" && rustc --version | awk '{print $2}')"
_ramm_library="$RAMM_ROOT/.toolchain/rust-src-$_ramm_rustc_semver/usr/lib/rustlib/src/rust/library"
if [ ! -f "$_ramm_library/core/src/lib.rs" ]; then
    echo "embedded-env: no rust-src for rustc $_ramm_rustc_semver at $_ramm_library;" \
        "run scripts/setup-embedded.sh first" >&2
    unset _ramm_rustc_semver _ramm_library
    return 1 2>/dev/null || exit 1
fi
export RUSTC_BOOTSTRAP=1
export __CARGO_TESTS_ONLY_SRC_ROOT="$_ramm_library"
unset _ramm_rustc_semver _ramm_library
