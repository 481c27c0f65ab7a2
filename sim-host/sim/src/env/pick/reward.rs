//! The pick reward, term by term (the paper's reward table, pick column; adapted from
//! ManiSkill3's PickCube-v1).
//!
//! `r_t = Δt · Σ_i w_i · r_i`, with Δt the **control period** 1/30 s by default
//! ([`PickConfig::reward_dt_is_control_period`](super::config::PickConfig)), as for navigation
//! (see [`crate::env::reward`]): IsaacLab's reward manager multiplies by the env step, not by the
//! 1/120 s the paper prints; the printed choice is one config switch away and scales returns
//! by ¼.
//!
//! The terms as printed, with two readings made explicit:
//!
//! - **Obj–goal** is `1 − tanh(‖p_obj − g‖)` with no ×5 inside the tanh and no grasp gating, as
//!   the table prints it (ManiSkill gates it by the grasp; set `obj_goal_requires_grasp`).
//! - **Pick success** is *additive* (`𝟙_vel(1.5) · 𝟙_placed(0.15)`, weight 20), not ManiSkill's
//!   overwrite; it is paid on every step the cube is held at the goal, since success does not
//!   end a pick episode.
//!
//! "Termination" is paid on the step a failure ends the episode (base–table collision, cube
//! dropped or displaced); the time-out is a truncation and pays nothing.

use super::config::PickRewardWeights;

/// Number of pick reward terms.
pub const PICK_TERMS: usize = 9;

/// Names of the terms, in [`PickTerms`] order (for logs and plots).
pub const PICK_TERM_NAMES: [&str; PICK_TERMS] = [
    "ee_object",
    "grasp",
    "obj_goal",
    "static_vel",
    "pick_success",
    "termination",
    "action_rate",
    "arm_vel",
    "base_vel",
];

/// What one step's reward is computed from (true, noise-free state after the step).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PickStepFacts {
    /// `‖p_ee − p_obj‖` (TCP to cube centre, m).
    pub ee_obj_dist: f32,
    /// The grasp rule holds.
    pub grasped: bool,
    /// `‖p_obj − g‖` (m).
    pub obj_goal_dist: f32,
    /// `‖v_obj‖` (m/s).
    pub obj_speed: f32,
    /// `‖q̇_arm‖`.
    pub arm_vel: f32,
    /// `‖v_base‖` (planar twist norm).
    pub base_vel: f32,
    /// The episode ended in a failure on this step.
    pub terminated: bool,
    /// `‖a_t − a_{t−1}‖` (raw actions).
    pub action_rate: f32,
}

/// The thresholds the indicator terms use.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PickThresholds {
    /// `ρ` of the static-velocity term (m).
    pub placed_static_radius: f32,
    /// `ρ` of the pick-success term (m).
    pub success_radius: f32,
    /// `ν` of the pick-success term (m/s).
    pub success_speed: f32,
    /// Gate the obj–goal term by the grasp flag.
    pub obj_goal_requires_grasp: bool,
}

impl PickThresholds {
    /// The paper's values: 0.25 m, 0.15 m, 1.5 m/s, no gating.
    pub const PAPER: PickThresholds = PickThresholds {
        placed_static_radius: 0.25,
        success_radius: 0.15,
        success_speed: 1.5,
        obj_goal_requires_grasp: false,
    };
}

/// The weighted, Δt-scaled terms of one step; their sum is the reward.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PickTerms(pub [f32; PICK_TERMS]);

impl PickTerms {
    /// The reward: the sum of the terms, in order.
    pub fn total(&self) -> f32 {
        self.0.iter().sum()
    }

    /// The term called `name` (one of [`PICK_TERM_NAMES`]).
    pub fn get(&self, name: &str) -> Option<f32> {
        PICK_TERM_NAMES.iter().position(|n| *n == name).map(|i| self.0[i])
    }
}

/// Whether the pick-success indicator holds: cube slower than `ν` and within `ρ` of the goal.
pub fn pick_success(f: &PickStepFacts, th: &PickThresholds) -> bool {
    f.obj_speed < th.success_speed && f.obj_goal_dist < th.success_radius
}

/// The reward terms of one step with weights `w`, thresholds `th` and time step `dt`.
pub fn pick_terms(
    w: &PickRewardWeights,
    f: &PickStepFacts,
    th: &PickThresholds,
    dt: f32,
) -> PickTerms {
    let ind = |b: bool| if b { 1.0 } else { 0.0 };
    let obj_goal = 1.0 - f.obj_goal_dist.tanh();
    let raw = [
        (w.ee_object, 1.0 - (5.0 * f.ee_obj_dist).tanh()),
        (w.grasp, ind(f.grasped)),
        (w.obj_goal, if th.obj_goal_requires_grasp { obj_goal * ind(f.grasped) } else { obj_goal }),
        (
            w.static_vel,
            (1.0 - ((f.arm_vel + f.base_vel) / 3.0).tanh())
                * ind(f.obj_goal_dist < th.placed_static_radius),
        ),
        (w.pick_success, ind(pick_success(f, th))),
        (w.termination, ind(f.terminated)),
        (w.action_rate, f.action_rate),
        (w.arm_vel, f.arm_vel),
        (w.base_vel, f.base_vel),
    ];
    PickTerms(raw.map(|(wi, ri)| dt * wi * ri))
}
