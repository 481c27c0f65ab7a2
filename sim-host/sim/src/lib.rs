//! `ramm-sim`: a simulated Toyota HSR for the paper's navigation and pick tasks, vectorised for
//! training. No command line, no HAL, no libtorch: the simulator alone.
//!
//! | module | owns |
//! |---|---|
//! | [`geometry`] | poses, primitives, scenes; analytic ray casts and overlap tests |
//! | [`robot`] | HSR forward kinematics from the URDF, link collision primitives, base and arm servo models |
//! | [`sensors`] | the 87×58 head depth camera and the 11×11 height scan (one analytic caster) |
//! | [`render`] | top-down episode pictures, depth images and charts as PNG |
//! | [`env`](mod@env) | the navigation and pick tasks, rewards, curricula, the vectorised env API |
//!
//! Observations are assembled with `ramm-core`'s layout code ([`ramm_core::obs`]) and actions
//! go through `ramm-core`'s post-processing ([`ramm_core::action`]): the simulator and the robot
//! share one definition of both.

pub mod env;
pub mod geometry;
pub mod render;
pub mod robot;
pub mod sensors;
