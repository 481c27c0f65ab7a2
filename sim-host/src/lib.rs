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
pub mod blob_file;
pub mod env;
pub mod eval;
pub mod geometry;
pub mod hal_sim;
pub mod onnx;
pub mod quantize;
pub mod render;
pub mod robot;
pub mod sensors;
pub mod train;

/// The source commit (`git rev-parse`), or `unknown`: the provenance of weights this program
/// writes.
pub fn git_commit() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}
