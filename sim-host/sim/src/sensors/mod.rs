//! The robot's sensors, on the shared analytic ray caster of [`crate::geometry`].
//!
//! | file | sensor | output |
//! |---|---|---|
//! | `depth.rs` | [`DepthCamera`]: the head camera, 87×58 z-depth with tile culling; [`add_depth_noise`] | `[f32; DEPTH_LEN]`, row-major |
//! | `height_scan.rs` | [`HeightScanner`]: the teacher's 11×11 scan ahead of the base | `[f32; SCAN_LEN]`, x inner |
//!
//! Sizes and clip limits come from [`ramm_core::obs`]; both sensors write into caller-owned
//! arrays and keep their scratch between calls. Self-view: the camera sees the robot's own links
//! ([`crate::geometry::Tag::Robot`]) and the moving cylinder, except a link that contains the
//! camera (front-face rule); the height scan sees neither by default (see `height_scan.rs`).

mod depth;
mod height_scan;

pub use depth::{
    CameraModel, DEFAULT_TILE, DEPTH_NOISE, DepthCamera, Intrinsics, add_depth_noise, drop_returns,
    optical_pose,
};
pub use height_scan::{HeightScanner, SCAN_HEIGHT, SCAN_OFFSET};
