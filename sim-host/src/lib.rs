//! `ramm-sim-host`: the host side of ramm — a simulated Toyota HSR for the paper's navigation and
//! pick tasks, vectorised for training, plus the `ramm` command-line program.
//!
//! | module | owns |
//! |---|---|
//! | [`algo`] | GAE, SR(λ) quantile targets, the quantile-L1 loss (fast and naive), the Gaussian KL |
//! | [`geometry`] | poses, primitives, scenes; analytic ray casts and overlap tests |
//! | [`robot`] | HSR forward kinematics from the URDF, link collision primitives, base and arm servo models |
//! | [`sensors`] | the 87×58 head depth camera and the 11×11 height scan (one analytic caster) |
//! | [`render`] | top-down episode pictures and depth images as PNG |
//! | [`env`](mod@env) | the navigation and pick tasks, rewards, curricula, the vectorised env API |
//!
//! Observations are assembled with `ramm-core`'s layout code ([`ramm_core::obs`]) and actions
//! go through `ramm-core`'s post-processing ([`ramm_core::action`]): the simulator and the robot
//! share one definition of both.

pub mod algo;
pub mod atomic;
pub mod blob_file;
pub mod env;
pub mod eval;
pub mod geometry;
pub mod hal_sim;
pub mod input;
pub mod onnx;
pub mod quantize;
pub mod render;
pub mod robot;
pub mod sensors;
pub mod train;

/// The source commit this program was built from (`-dirty` when the build's tracked files
/// differed from it; `unknown` outside a git checkout): the provenance of weights it writes.
/// Fixed at build time by `build.rs`, so a binary kept for a long run names its own source, not
/// the checkout's state when the run ends.
pub fn git_commit() -> String {
    env!("RAMM_BUILD_COMMIT").to_string()
}
