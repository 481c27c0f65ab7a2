#!/usr/bin/env bash
# ramm's whole test suite — the README's test command and what CI runs (.ci/run).
#
# On a fresh Debian 12 machine (as root) it installs what it needs first: QEMU, Debian's rust-src
# for the thumb `core` (scripts/setup-embedded.sh), libtorch from PyPI for the trainer
# (scripts/setup-torch.sh), ONNX Runtime from PyPI (scripts/onnx-check.sh), valgrind, and
# cargo-fuzz on the nightly.
#
#   1. cargo fmt --check, clippy -D warnings (all targets), cargo doc without warnings, also with
#      the HAL's `socketcan` feature and the trainer's `train` feature
#   2. host tests: unit, property, integration, golden traces, doctests (cargo test --workspace),
#      the trainer's tests (references, export parity, learning, SIGKILL resume) and, in
#      release, the shipped student closing the loop through the HAL in the simulator and the
#      int8 student's error, action by action, on its quantisation report's check episodes
#   3. the no-alloc proof: ramm-core + ramm-weights for thumbv7em-none-eabihf with -Zbuild-std=core
#   4. the firmware under QEMU (Cortex-M4F and M7), f32 and int8, bit-exact against the host's
#      golden traces, the RTIC 2 30 Hz app and the HAL on the MCU (hal-loop); then the STM32H743
#      board firmware built and its memory map checked from the ELF (scripts/board-check.sh)
#   5. constant-time evidence: identical callgrind instruction counts of the step across inputs,
#      for the f32 and the int8 student
#   6. the real SocketCAN round trip in a throw-away QEMU x86 VM (Debian kernel, vcan)
#   7. the ROS 1 backend against Debian's real ROS master and a rospy fake HSR-B, with its
#      fault cases, in real time (scripts/ros-test.sh; installs ros-core and rospy)
#   8. a fuzz run of the weights-blob and manifest parsers, the CAN decoder, receiver and
#      candump parser and the TOML configs (RAMM_FUZZ_RUNS, default 1 000 000 inputs per target)
#
# Step 2 also runs the exported ONNX student in ONNX Runtime from PyPI (scripts/onnx-check.sh;
# tract runs it in the host tests).
#
# Usage: scripts/test.sh            (RAMM_SKIP_FUZZ=1 skips step 8)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
START=$SECONDS
# A one-shot build gains nothing from incremental state (2 GB of a 15 GB clean-clone build).
export CARGO_INCREMENTAL=0
stage() {
    printf '\n=== %s (%ds) ===\n' "$*" $((SECONDS - START))
    df -h --output=avail,target "$ROOT" | tail -n1 | awk '{print "disk: " $1 " free on " $2}'
}

stage "setup"
scripts/setup-embedded.sh
. scripts/torch-env.sh
if ! command -v valgrind >/dev/null; then
    apt-get update -qq && apt-get install -y -qq valgrind >/dev/null
fi

stage "format, lints, docs"
cargo fmt --all --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo clippy -p ramm-hal --features socketcan --all-targets --locked -- -D warnings
cargo clippy -p ramm-hal --features ros --all-targets --locked -- -D warnings
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked
RUSTDOCFLAGS="-D warnings" cargo doc -p ramm-hal --features socketcan --no-deps --locked
RUSTDOCFLAGS="-D warnings" cargo doc -p ramm-hal --features ros --no-deps --locked
cargo clippy -p ramm-train --features torch --all-targets --locked -- -D warnings
cargo clippy -p ramm --features train --all-targets --locked -- -D warnings
cargo clippy -p ramm-benches --features tch --all-targets --locked -- -D warnings
RUSTDOCFLAGS="-D warnings" cargo doc -p ramm-train --features torch --no-deps --locked

stage "host tests"
# The processor and the kernel levels the kernel tests run at. RAMM_EXPECT_LEVEL (baseline,
# avx2, avx512-vnni; default: what this processor offers) makes them fail unless that level
# ran; a level the processor lacks is reported SKIPPED (QEMU's TCG, the one x86 emulator here,
# does not implement AVX-512, so there is no emulated run of the VNNI kernels).
grep -m1 'model name' /proc/cpuinfo || true
cargo test --workspace --locked
cargo test -p ramm-tests --locked --test kernel_levels -- --nocapture 2>&1 | grep -E 'kernel_levels|test result'
cargo test -p ramm-core --locked --test quant the_kernel_levels -- --nocapture 2>&1 | grep -E 'quant: |test result'
cargo test -p ramm-hal --features socketcan --locked
cargo test -p ramm-train --features torch --locked --test train --test fused_encoder --test fused_critic
cargo test -p ramm --features train --locked --test train_resume --test critic
cargo test --release -p ramm-tests --locked --test loop_in_sim
scripts/onnx-check.sh

stage "no-alloc thumb build"
scripts/thumb-check.sh

stage "firmware under QEMU"
scripts/firmware.sh

stage "board firmware (STM32H743): build and memory map"
scripts/board-check.sh

stage "constant-time step"
scripts/constant-time.sh
# Negative control: a callgrind toggle that matches no function must fail the check.
if RAMM_CT_TOGGLE='*no_such_function*' scripts/constant-time.sh >/dev/null 2>&1; then
    echo "constant-time: the check passed with a toggle that matches nothing" >&2
    exit 1
fi

stage "SocketCAN in a VM"
scripts/vm-can-test.sh

stage "ROS 1: the HSR backend against a real master"
scripts/ros-test.sh

if [ "${RAMM_SKIP_FUZZ:-0}" != 1 ]; then
    stage "fuzz"
    scripts/fuzz.sh "${RAMM_FUZZ_RUNS:-1000000}"
    # Negative control: a target that does not exist must fail the fuzz step.
    if RAMM_FUZZ_TARGETS=no_such_target scripts/fuzz.sh 1 >/dev/null 2>&1; then
        echo "fuzz: the fuzz step passed with a target that does not exist" >&2
        exit 1
    fi
fi

stage "all checks passed"
