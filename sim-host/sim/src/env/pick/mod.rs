//! The pick task: grasp a 7.5 cm cube from a table and hold it at a goal above the table
//! (the paper's "Pick Task", rewards adapted from ManiSkill3's PickCube-v1).
//!
//! | module | owns |
//! |---|---|
//! | [`config`] | [`PickConfig`]: typed, defaulted, validated settings (TOML) |
//! | [`world`] | [`PickWorld`]: the per-env rapier3d scene (table, cube, kinematic palm, motor-driven finger pads) and the grasp rule |
//! | [`reward`] | the reward terms of the paper's pick column |
//! | [`reach`] | the HSR's side-grasp posture (arm joints for a TCP height) |
//! | [`task`] | [`PickTask`]: the [`Env`](crate::env::vec_env::Env) — reset, curriculum, step, observations |
//! | [`scripted`] | [`ScriptedPicker`]: a hand-written controller that solves the task |
//!
//! ```
//! use ramm_sim::env::pick::{PickConfig, PickTask, ScriptedPicker};
//! use ramm_sim::env::rng::Rng;
//! use ramm_sim::env::vec_env::Env;
//!
//! let mut task = PickTask::new(std::sync::Arc::new(PickConfig::default()));
//! let mut rng = Rng::for_episode(1, 0, 0);
//! task.reset(&mut rng);
//! let mut picker = ScriptedPicker::new();
//! for _ in 0..60 {
//!     let a = picker.action(&task);
//!     task.step(&a, &mut rng);
//! }
//! assert!(task.episode().grasped_ever, "level 0 starts with the hand around the cube");
//! ```

pub mod config;
pub mod reach;
pub mod reward;
pub mod scripted;
pub mod task;
pub mod world;

pub use config::{GraspRule, PickConfig, PickPhysics, PickRewardWeights, PickTerm};
pub use reward::{PICK_TERM_NAMES, PickStepFacts, PickTerms, PickThresholds, pick_terms};
pub use scripted::{Phase, ScriptedPicker};
pub use task::{PickEpisode, PickOutcome, PickTask};
pub use world::{Finger, FingerContact, PickWorld, Table, grasp_rule};
