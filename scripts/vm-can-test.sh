#!/usr/bin/env bash
# The real SocketCAN test: the `socketcan` backend of ramm-hal against the simulated HSR node over
# `vcan0`, inside a throw-away QEMU x86-64 VM (this host's kernel has no AF_CAN).
#
#   1. tools: qemu-system-x86 and busybox-static from apt when missing (needs root);
#   2. Debian's kernel: the version `linux-image-amd64` depends on, fetched with
#      `apt-get download` through this machine's apt sources; only its image and its modules
#      can, can-raw, can-dev, vcan are unpacked;
#   3. the test program `ramm-hal-vmtest` (hal/src/bin/vmtest.rs), built static
#      (`-C target-feature=+crt-static`, host std target);
#   4. an initramfs of busybox, the modules and the program (`busybox cpio -o -H newc`);
#   5. the VM under TCG with a time limit; its console goes to target/vm/console.log;
#   6. the verdict: the program's `VMTEST N passed, M failed` line.
#
# Downloads and builds are cached under target/vm/; a warm run takes well under a minute.
#
# Exit status: 0 all passed; 1 a test failed (or the program did not build, or the VM gave no
# verdict); 2 the test cannot start here (no root for installing, no package, no kernel, no CAN
# modules, QEMU does not boot) — always with a line starting `vm-can-test: CANNOT START:`.
#
# Usage: scripts/vm-can-test.sh        (RAMM_VM_TIMEOUT=seconds for the VM, default 180)
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VM="$ROOT/target/vm"
JOBS="${CARGO_BUILD_JOBS:-1}"
VM_TIMEOUT="${RAMM_VM_TIMEOUT:-180}"
TARGET=x86_64-unknown-linux-gnu
START=$SECONDS

log() { printf 'vm-can-test: %s\n' "$*"; }
cannot_start() { printf 'vm-can-test: CANNOT START: %s\n' "$*" >&2; exit 2; }
fail() { printf 'vm-can-test: FAILED: %s\n' "$*" >&2; exit 1; }

mkdir -p "$VM"

# --- 1. tools ------------------------------------------------------------------------------------
is_static() { ! readelf -l "$1" 2>/dev/null | grep -q 'Requesting program interpreter'; }
apt_updated=0
apt_install() {
    [ "$(id -u)" -eq 0 ] || cannot_start "missing $* and not root to install it"
    if [ "$apt_updated" -eq 0 ]; then
        apt-get update -qq >/dev/null 2>&1 || cannot_start "apt-get update failed"
        apt_updated=1
    fi
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$@" >/dev/null 2>&1 \
        || cannot_start "apt-get install $* failed"
}
command -v readelf >/dev/null || apt_install binutils
command -v qemu-system-x86_64 >/dev/null || apt_install qemu-system-x86
if [ ! -x /bin/busybox ] || ! is_static /bin/busybox; then apt_install busybox-static; fi
is_static /bin/busybox || cannot_start "/bin/busybox is not static"
command -v cargo >/dev/null || cannot_start "cargo is not on PATH"

# --- 2. the kernel -------------------------------------------------------------------------------
kernel_package() {
    apt-cache depends linux-image-amd64 2>/dev/null \
        | sed -n 's/^ *Depends: \(linux-image-[0-9][^ ]*-amd64\)$/\1/p' | head -n1
}
PKG="$(kernel_package)"
if [ -z "$PKG" ] && [ "$(id -u)" -eq 0 ]; then
    apt-get update -qq >/dev/null 2>&1 || true
    PKG="$(kernel_package)"
fi
[ -n "$PKG" ] || cannot_start "apt offers no linux-image-amd64 (no Debian apt sources?)"
KVER="${PKG#linux-image-}"
KDIR="$VM/kernel-$KVER"
if [ ! -f "$KDIR/boot/vmlinuz-$KVER" ]; then
    log "fetching $PKG"
    mkdir -p "$VM/debs"
    (cd "$VM/debs" && apt-get download "$PKG" >/dev/null 2>&1) || cannot_start "apt-get download $PKG failed"
    DEB="$(ls "$VM/debs/${PKG}_"*.deb 2>/dev/null | head -n1)"
    [ -n "$DEB" ] || cannot_start "no .deb for $PKG after download"
    # Only the kernel image and the four CAN modules are unpacked (about 15 MB of the
    # package's 400 MB of modules), and the package is removed after.
    rm -rf "$KDIR.tmp"
    mkdir -p "$KDIR.tmp"
    dpkg-deb --fsys-tarfile "$DEB" \
        | tar -x -C "$KDIR.tmp" --wildcards \
            "./boot/vmlinuz-$KVER" './lib/modules/*/kernel/*/can.ko*' \
            './lib/modules/*/kernel/*/can-raw.ko*' './lib/modules/*/kernel/*/can-dev.ko*' \
            './lib/modules/*/kernel/*/vcan.ko*' \
        || cannot_start "unpacking the kernel and the CAN modules from $DEB failed"
    mv "$KDIR.tmp" "$KDIR"
    rm -f "$DEB"
fi
VMLINUZ="$KDIR/boot/vmlinuz-$KVER"
[ -f "$VMLINUZ" ] || cannot_start "no kernel image in $PKG"

MODDIR="$KDIR/lib/modules/$KVER/kernel"
module() { # name -> path of its (possibly compressed) .ko
    find "$MODDIR" -name "$1.ko" -o -name "$1.ko.xz" -o -name "$1.ko.zst" | head -n1
}

# --- 3. the test program -------------------------------------------------------------------------
log "building ramm-hal-vmtest (static, $TARGET)"
BUILD_LOG="$VM/build.log"
if ! (cd "$ROOT" && RUSTFLAGS="-C target-feature=+crt-static" cargo build -j"$JOBS" --release \
        --locked -p ramm-hal --features socketcan --bin ramm-hal-vmtest --target "$TARGET" \
        --target-dir "$VM/cargo") >"$BUILD_LOG" 2>&1; then
    tail -n 30 "$BUILD_LOG" >&2
    fail "ramm-hal-vmtest did not build (log: $BUILD_LOG)"
fi
BIN="$VM/cargo/$TARGET/release/ramm-hal-vmtest"
is_static "$BIN" || fail "$BIN is not static"

# --- 4. the initramfs ----------------------------------------------------------------------------
INITRAMFS="$VM/initramfs"
rm -rf "$INITRAMFS"
mkdir -p "$INITRAMFS"/{bin,dev,proc,sys,tmp,modules}
cp /bin/busybox "$INITRAMFS/bin/busybox"
for tool in sh mount insmod poweroff echo sleep; do ln -s busybox "$INITRAMFS/bin/$tool"; done
for m in can can-raw can-dev vcan; do
    src="$(module "$m")"
    [ -n "$src" ] || cannot_start "kernel $KVER has no $m module"
    case "$src" in
        *.xz) xz -dc "$src" >"$INITRAMFS/modules/$m.ko" ;;
        *.zst) zstd -qdc "$src" >"$INITRAMFS/modules/$m.ko" ;;
        *) cp "$src" "$INITRAMFS/modules/$m.ko" ;;
    esac
done
cp "$BIN" "$INITRAMFS/ramm-hal-vmtest"
cat >"$INITRAMFS/init" <<'EOF'
#!/bin/sh
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
echo "VMTEST booted"
for m in can can-raw can-dev vcan; do
    insmod /modules/$m.ko || echo "VMTEST insmod $m failed"
done
/ramm-hal-vmtest
echo "VMTEST rc=$?"
poweroff -f
EOF
chmod +x "$INITRAMFS/init"
(cd "$INITRAMFS" && find . | busybox cpio -o -H newc 2>/dev/null | gzip -1 >"$VM/initrd.gz") \
    || cannot_start "building the initramfs failed"

# --- 5. the VM -----------------------------------------------------------------------------------
CONSOLE="$VM/console.log"
log "booting $KVER under TCG (limit ${VM_TIMEOUT} s)"
VM_START=$SECONDS
set +e
timeout "$VM_TIMEOUT" qemu-system-x86_64 -accel tcg -m 256M -kernel "$VMLINUZ" \
    -initrd "$VM/initrd.gz" -append "console=ttyS0 panic=-1 edd=off quiet" \
    -nographic -no-reboot </dev/null >"$CONSOLE" 2>&1
qemu_rc=$?
set -e
VM_SECONDS=$((SECONDS - VM_START))

# --- 6. the verdict ------------------------------------------------------------------------------
tr -d '\r' <"$CONSOLE" | grep '^VMTEST' || true
if ! grep -q 'VMTEST booted' "$CONSOLE"; then
    tail -n 20 "$CONSOLE" >&2
    cannot_start "the VM did not boot (qemu exit $qemu_rc; console: $CONSOLE)"
fi
if grep -q 'VMTEST insmod .* failed' "$CONSOLE"; then
    cannot_start "the VM kernel could not load its CAN modules (console: $CONSOLE)"
fi
VERDICT="$(tr -d '\r' <"$CONSOLE" | grep -E '^VMTEST [0-9]+ passed, [0-9]+ failed$' | tail -n1 || true)"
[ -n "$VERDICT" ] || fail "no verdict from the VM (qemu exit $qemu_rc after ${VM_SECONDS} s; console: $CONSOLE)"
log "VM ran ${VM_SECONDS} s, whole script $((SECONDS - START)) s"
echo "$VERDICT"
if echo "$VERDICT" | grep -qE '^VMTEST [1-9][0-9]* passed, 0 failed$'; then
    exit 0
fi
fail "$VERDICT"
