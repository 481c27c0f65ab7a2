//! The tasks and the vectorised env API.

pub mod config;
pub mod curriculum;
pub mod nav;
pub mod nav_scene;
pub mod pick;
pub mod reward;
pub mod rng;
pub mod vec_env;

/// The number of curriculum levels of `task` under these task configs (its top level is one
/// less): the one place the trainer, the distiller and the evaluation look it up.
pub fn levels(
    task: ramm_core::obs::Task,
    nav: &config::NavConfig,
    pick: &pick::config::PickConfig,
) -> u32 {
    match task {
        ramm_core::obs::Task::Navigation => nav.levels,
        ramm_core::obs::Task::Pick => pick.levels,
    }
}
