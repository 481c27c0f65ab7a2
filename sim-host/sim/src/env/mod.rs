//! The tasks and the vectorised env API.

pub mod config;
pub mod curriculum;
pub mod nav;
pub mod nav_scene;
pub mod pick;
pub mod reward;
pub mod rng;
pub mod vec_env;
