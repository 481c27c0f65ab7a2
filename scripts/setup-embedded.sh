#!/usr/bin/env bash
# Install what the embedded checks need, from Debian's registry only (no rustup downloads):
#   - apt packages: qemu-system-arm (firmware), qemu-system-x86 + busybox-static (SocketCAN VM test);
#   - Debian's `rust-src` matching the pinned toolchain, extracted into <repo>/.toolchain/ so that
#     `-Zbuild-std=core` can build `core` for thumbv7em-none-eabihf (see scripts/embedded-env.sh).
#
# Idempotent and fast when already done. Runs as root (CI and a fresh Debian 12 machine).
# The system apt sources are not touched: trixie-backports is used through a private sources list.
#
# Usage: scripts/setup-embedded.sh
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
TOOLCHAIN_DIR="$ROOT/.toolchain"

# Debian's rust-src for the pinned toolchain (rust-toolchain.toml). Bump both together.
RUST_SRC_DEB_VERSION="1.95.0+dfsg1-2~bpo13+1"
RUST_SRC_SUITE="trixie-backports"
# The Debian mirror is the one this machine's apt is already configured with (the first `URIs:`
# or `deb` line of the system sources that serves the main archive); RAMM_DEBIAN_MIRROR overrides.
debian_mirror() {
    local uri
    uri="$(sed -n 's/^URIs: *\(\S*debian\)\/\?$/\1/p' /etc/apt/sources.list.d/*.sources 2>/dev/null | head -n1)"
    [ -n "$uri" ] || uri="$(sed -n 's/^deb \(\[[^]]*\] \)\?\(\S*debian\)\/\? .*/\2/p' /etc/apt/sources.list 2>/dev/null | head -n1)"
    printf '%s' "$uri"
}
RUST_SRC_MIRROR="${RAMM_DEBIAN_MIRROR:-$(debian_mirror)}"

# llvm-14: llvm-objdump, llvm-readelf and llvm-nm for scripts/callgraph.py (panic-reach.sh,
# board-check.sh).
APT_PACKAGES=(qemu-system-arm qemu-system-x86 busybox-static llvm-14)

log() { printf 'setup-embedded: %s\n' "$*"; }
die() { printf 'setup-embedded: ERROR: %s\n' "$*" >&2; exit 1; }

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null 2>&1 || die "must run as root (or with sudo available)"
    SUDO="sudo"
fi

# --- 1. Debian packages --------------------------------------------------------------------------
missing=()
for p in "${APT_PACKAGES[@]}"; do
    if [ "$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null)" != "install ok installed" ]; then
        missing+=("$p")
    fi
done
if [ "${#missing[@]}" -eq 0 ]; then
    log "apt packages already installed: ${APT_PACKAGES[*]}"
else
    log "installing apt packages: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    $SUDO apt-get update -qq
    $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
    log "installed: ${missing[*]}"
fi
qemu-system-arm --version | head -n1 | sed 's/^/setup-embedded: /'

# --- 2. rust-src for -Zbuild-std -----------------------------------------------------------------
rustc_version="$(cd "$ROOT" && rustc --version)" || die "rustc not found (pinned toolchain in rust-toolchain.toml)"
rustc_semver="$(printf '%s\n' "$rustc_version" | awk '{print $2}')"
deb_upstream="${RUST_SRC_DEB_VERSION%%+*}"
if [ "$rustc_semver" != "$deb_upstream" ]; then
    die "pinned toolchain is '$rustc_version' but this script fetches Debian rust-src $RUST_SRC_DEB_VERSION \
(upstream $deb_upstream); -Zbuild-std needs the exact same version. Update RUST_SRC_DEB_VERSION in $0 \
(see: apt-cache madison rust-src on $RUST_SRC_SUITE) or the pin in rust-toolchain.toml."
fi

SRC_DIR="$TOOLCHAIN_DIR/rust-src-$deb_upstream"
LIBRARY="$SRC_DIR/usr/lib/rustlib/src/rust/library"
STAMP="$SRC_DIR/.installed"
# The source's own release notes must name the same release as rustc (1.95.0 -> "Version 1.95").
check_release_notes() {
    local want="${rustc_semver%.*}" got
    got="$(grep -m1 '^Version ' "$SRC_DIR/usr/lib/rustlib/src/rust/RELEASES.md" | awk '{print $2}')"
    [ "$got" = "$want" ] || [ "$got" = "$rustc_semver" ] \
        || die "rust-src in $SRC_DIR is release '$got' (RELEASES.md) but rustc is $rustc_semver"
}
if [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$RUST_SRC_DEB_VERSION" ] && [ -f "$LIBRARY/core/src/lib.rs" ]; then
    check_release_notes
    log "rust-src $RUST_SRC_DEB_VERSION already extracted at ${LIBRARY#"$ROOT"/}"
else
    APT_DIR="$TOOLCHAIN_DIR/apt"
    mkdir -p "$APT_DIR/lists/partial" "$APT_DIR/cache/archives/partial" "$APT_DIR/debs"
    [ -n "$RUST_SRC_MIRROR" ] || die "no Debian mirror in /etc/apt/sources.list{,.d}; set RAMM_DEBIAN_MIRROR"
    echo "deb $RUST_SRC_MIRROR $RUST_SRC_SUITE main" > "$APT_DIR/sources.list"
    APT_OPTS=(
        -o "Dir::Etc::SourceList=$APT_DIR/sources.list"
        -o "Dir::Etc::SourceParts=/dev/null"
        -o "Dir::State::Lists=$APT_DIR/lists"
        -o "Dir::Cache=$APT_DIR/cache"
        -o "APT::Sandbox::User=root"
    )
    log "fetching rust-src $RUST_SRC_DEB_VERSION from $RUST_SRC_SUITE (private apt lists in ${APT_DIR#"$ROOT"/}; system sources untouched)"
    apt-get "${APT_OPTS[@]}" update -qq
    (cd "$APT_DIR/debs" && rm -f rust-src_*.deb && apt-get "${APT_OPTS[@]}" download -qq "rust-src=$RUST_SRC_DEB_VERSION")
    deb="$(ls "$APT_DIR"/debs/rust-src_*.deb)"
    got="$(dpkg-deb -f "$deb" Version)"
    [ "$got" = "$RUST_SRC_DEB_VERSION" ] || die "downloaded rust-src has version $got, wanted $RUST_SRC_DEB_VERSION"
    rm -rf "$SRC_DIR"
    mkdir -p "$SRC_DIR"
    dpkg-deb -x "$deb" "$SRC_DIR"
    [ -f "$LIBRARY/core/src/lib.rs" ] || die "rust-src package has no library/core at $LIBRARY"
    check_release_notes
    echo "$RUST_SRC_DEB_VERSION" > "$STAMP"
    rm -f "$deb"
    log "extracted rust-src $got to ${LIBRARY#"$ROOT"/}"
fi

# Record where the library lives for scripts/embedded-env.sh.
echo "$LIBRARY" > "$TOOLCHAIN_DIR/rust-src-library.path"
log "toolchain '$rustc_version' + Debian rust-src $RUST_SRC_DEB_VERSION ready; use: source scripts/embedded-env.sh"
