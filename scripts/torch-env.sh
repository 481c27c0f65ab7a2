# Source this to build and run the `train` feature: installs libtorch if needed, exports LIBTORCH.
#   . scripts/torch-env.sh && cargo run --release -p ramm --features train -- train …
# The binary carries an rpath to $LIBTORCH/lib (sim-host/build.rs), so running needs no
# LD_LIBRARY_PATH.
LIBTORCH="$("$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/setup-torch.sh" | tail -n1)"
export LIBTORCH
