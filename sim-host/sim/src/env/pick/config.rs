//! Typed, defaulted pick-task configuration, read from TOML (the pattern of
//! [`crate::env::config`]).
//!
//! Every field has a default — the paper's value where it gives one, else a documented choice —
//! and unknown fields are errors. [`PickConfig::from_toml`] validates ranges after parsing.
//!
//! Frames used by the scene fields: the table is axis-aligned in the world with its **near edge
//! on the line x = 0** (the robot starts at x < 0, facing +x), centred on y = 0. "Depth" is the
//! distance of a point from that edge along +x.

use serde::{Deserialize, Serialize};

pub use crate::env::config::{BetaSampling, ConfigError};
use crate::env::config::{due, non_negative, ordered, paper_env_steps, positive};

/// Weights of the pick reward terms (the paper's reward table, pick column).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PickRewardWeights {
    /// `1 − tanh(5·‖p_ee − p_obj‖)`.
    pub ee_object: f32,
    /// `𝟙_grasp` (the two-finger contact rule).
    pub grasp: f32,
    /// `1 − tanh(‖p_obj − g‖)`.
    pub obj_goal: f32,
    /// `(1 − tanh((‖q̇_arm‖ + ‖v_base‖)/3)) · 𝟙(‖p_obj − g‖ < placed_static_radius)`.
    pub static_vel: f32,
    /// `𝟙(‖v_obj‖ < success_speed) · 𝟙(‖p_obj − g‖ < success_radius)`.
    pub pick_success: f32,
    /// `𝟙(terminal)` (base collision, cube dropped or displaced).
    pub termination: f32,
    /// `‖a_t − a_{t−1}‖` (raw 9-D action).
    pub action_rate: f32,
    /// `‖q̇_arm‖`.
    pub arm_vel: f32,
    /// `‖v_base‖` (planar twist `(vx, vy, wz)`).
    pub base_vel: f32,
}

impl Default for PickRewardWeights {
    fn default() -> Self {
        Self {
            ee_object: 1.0,
            grasp: 5.0,
            obj_goal: 5.0,
            static_vel: 10.0,
            pick_success: 20.0,
            termination: -20.0,
            action_rate: -1e-4,
            arm_vel: -0.03,
            base_vel: -0.01,
        }
    }
}

/// Names of the pick reward terms.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PickTerm {
    /// See [`PickRewardWeights::ee_object`].
    EeObject,
    /// See [`PickRewardWeights::grasp`].
    Grasp,
    /// See [`PickRewardWeights::obj_goal`].
    ObjGoal,
    /// See [`PickRewardWeights::static_vel`].
    StaticVel,
    /// See [`PickRewardWeights::pick_success`].
    PickSuccess,
    /// See [`PickRewardWeights::termination`].
    Termination,
    /// See [`PickRewardWeights::action_rate`].
    ActionRate,
    /// See [`PickRewardWeights::arm_vel`].
    ArmVel,
    /// See [`PickRewardWeights::base_vel`].
    BaseVel,
}

impl PickTerm {
    /// The term's index in [`PICK_TERM_NAMES`](crate::env::pick::reward::PICK_TERM_NAMES) and
    /// the per-term reward sums.
    pub fn index(self) -> usize {
        self as usize
    }
}

/// A pick reward-weight change after a number of training env-steps.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PickWeightChange {
    /// Training env-steps (samples collected over all envs) from which the new weight applies.
    pub env_steps: u64,
    /// Which term.
    pub term: PickTerm,
    /// The new weight.
    pub weight: f32,
}

/// The paper's rollout length for pick (its "steps per episode").
pub const PAPER_PICK_STEPS_PER_ENV: u64 = 48;

/// The paper's pick reward schedule: arm velocity → −0.1 at iteration 300, action rate → −1 at
/// iteration 3500 — iterations of 4096 envs × 48 steps, so 59.0 M and 688.1 M env-steps.
pub fn paper_pick_schedule() -> Vec<PickWeightChange> {
    let at = |iteration| paper_env_steps(iteration, PAPER_PICK_STEPS_PER_ENV);
    vec![
        PickWeightChange { env_steps: at(300), term: PickTerm::ArmVel, weight: -0.1 },
        PickWeightChange { env_steps: at(3500), term: PickTerm::ActionRate, weight: -1.0 },
    ]
}

/// The grasp rule's thresholds (the paper's `F_min` and `θ_max`, ManiSkill's `is_grasping`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GraspRule {
    /// Each finger's contact force must exceed this (N).
    pub min_force: f32,
    /// The angle between each finger's contact force and its opening direction must not exceed
    /// this (degrees).
    pub max_angle_deg: f32,
}

impl Default for GraspRule {
    fn default() -> Self {
        Self { min_force: 0.5, max_angle_deg: 85.0 }
    }
}

/// The rapier3d scene's physical parameters (docs/reference/simulation.md §2.2a, §4).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PickPhysics {
    /// Cube edge (m; the authors' 0.075).
    pub cube_size: f32,
    /// Cube mass (kg; the authors' 0.3).
    pub cube_mass: f32,
    /// Cube friction coefficient (pairs combine with `max`, as the authors' cube does).
    pub cube_friction: f32,
    /// Finger-pad friction coefficient.
    pub pad_friction: f32,
    /// Table and floor friction coefficient.
    pub table_friction: f32,
    /// Mass of each finger pad (kg): a whole HSR finger (proximal, spring-proximal, mimic,
    /// distal and tip links: 0.01 + 0.044 + 0.01 + 0.028 + 0.01 kg in the URDF). Lighter pads
    /// sink deeper and let the cube creep along the pads (30 g: 9 mm over 2 s of holding).
    pub pad_mass: f32,
    /// Most force each finger's position motor applies (N): the grip force.
    pub grip_force: f32,
    /// Finger motor stiffness (N/m, force-based).
    pub finger_stiffness: f32,
    /// Finger motor damping (N·s/m, force-based).
    pub finger_damping: f32,
    /// Stiffness of the emulated finger linkage that keeps the pads symmetric (N/m; see
    /// [`PickWorld::drive`](super::world::PickWorld::drive)).
    pub centring_stiffness: f32,
    /// Damping of the emulated finger linkage (N·s/m).
    pub centring_damping: f32,
    /// Contact softness natural frequency (Hz; rapier's default 30 lets a 10 N grip sink 14 mm).
    pub contact_hz: f32,
    /// rapier's `normalized_allowed_linear_error` (m; default 0.005).
    pub allowed_linear_error: f32,
    /// Solver iterations per 120 Hz substep.
    pub solver_iterations: u32,
}

impl Default for PickPhysics {
    fn default() -> Self {
        Self {
            cube_size: 0.075,
            cube_mass: 0.3,
            cube_friction: 0.5,
            pad_friction: 1.0,
            table_friction: 0.5,
            pad_mass: 0.1,
            grip_force: 10.0,
            finger_stiffness: 2000.0,
            finger_damping: 60.0,
            centring_stiffness: 2000.0,
            centring_damping: 30.0,
            contact_hz: 60.0,
            allowed_linear_error: 0.001,
            solver_iterations: 4,
        }
    }
}

/// Pick task configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PickConfig {
    /// Episode length in 30 Hz control steps; the episode is truncated (a time-out) there.
    /// Success does not end a pick episode.
    pub episode_steps: u32,
    /// Reward weights at iteration 0.
    pub reward: PickRewardWeights,
    /// Reward-weight changes by training env-steps.
    pub schedule: Vec<PickWeightChange>,
    /// Multiply rewards by the control period (1/30 s, IsaacLab's `step_dt`) if true, by the
    /// paper's stated 1/120 s if false.
    pub reward_dt_is_control_period: bool,
    /// Gate the obj–goal term by the grasp flag (ManiSkill does; the paper's table does not).
    pub obj_goal_requires_grasp: bool,
    /// `ρ` of the static-velocity term's `𝟙_placed` (m; paper 0.25).
    pub placed_static_radius: f32,
    /// `ρ` of the pick-success term's `𝟙_placed` (m; paper 0.15).
    pub success_radius: f32,
    /// `ν` of the pick-success term's `𝟙_vel` (m/s; paper 1.5).
    pub success_speed: f32,
    /// The grasp rule.
    pub grasp: GraspRule,
    /// Curriculum levels (the paper: 20).
    pub levels: u32,
    /// Largest initial EE offset from the cube at the top level (m; paper 0.5).
    pub ee_obj_dist_max: f32,
    /// Half-range of the cube's xy perturbation around its nominal spot at the top level (m;
    /// paper 0.2).
    pub obj_xy_perturbation: f32,
    /// Half-range of the revolute arm joints' start perturbation at the top level (rad; paper 0.5).
    pub joint_perturbation: f32,
    /// Half-range of the arm lift's start perturbation at the top level (m; a choice: the paper's
    /// ±0.5 is in radians and does not fit a prismatic joint of 0.69 m travel).
    pub lift_perturbation: f32,
    /// Table top height range (m).
    pub table_top: [f32; 2],
    /// Table depth (x) range (m).
    pub table_depth: [f32; 2],
    /// Table width (y) range (m).
    pub table_width: [f32; 2],
    /// Nominal depth of the cube centre from the table's near edge (m).
    pub cube_depth: f32,
    /// Deepest cube centre (m from the near edge): the HSR's side-grasp reach minus the base
    /// radius and a margin.
    pub max_cube_depth: f32,
    /// Closest a cube centre may come to any table edge (m).
    pub edge_margin: f32,
    /// Half-range of the cube's yaw (rad; π/4 covers every orientation of a cube).
    pub cube_yaw: f32,
    /// Distance of the goal from the cube's resting centre (m). Its lower end should exceed
    /// `placed_static_radius`, so that neither the static-velocity nor the pick-success term
    /// pays before the cube has been moved.
    pub goal_distance: [f32; 2],
    /// Elevation of the goal above the horizontal through the cube's resting centre (degrees).
    pub goal_elevation_deg: [f32; 2],
    /// Azimuth range of the goal around the cube (rad; 0 points away from the robot, deeper
    /// into the table); the full circle by default.
    pub goal_azimuth: [f32; 2],
    /// Deepest goal (m from the table's near edge); goals are also kept within the arm's reach
    /// from a base clear of the table.
    pub max_goal_depth: f32,
    /// The cube counts as dropped when its centre falls this far below the table top (m).
    pub drop_below: f32,
    /// The cube counts as displaced when its centre is this far (xy) from its start (m); goals
    /// lie at most `goal_distance[1]·cos(goal_elevation_deg[0])` (0.28 m) away in xy.
    pub displace_limit: f32,
    /// Half-width of the uniform noise on joint positions, velocities and the EE pose (paper 0.01).
    pub proprio_noise: f32,
    /// Half-width of the uniform noise on the masked object position (m; paper 0.03).
    pub object_noise: f32,
    /// Half-width of the uniform depth noise (m; paper 0.1).
    pub depth_noise: f32,
    /// β sampling.
    pub beta: BetaSampling,
    /// Physics.
    pub physics: PickPhysics,
}

impl Default for PickConfig {
    fn default() -> Self {
        Self {
            episode_steps: 300,
            reward: PickRewardWeights::default(),
            schedule: paper_pick_schedule(),
            reward_dt_is_control_period: true,
            obj_goal_requires_grasp: false,
            placed_static_radius: 0.25,
            success_radius: 0.15,
            success_speed: 1.5,
            grasp: GraspRule::default(),
            levels: 20,
            ee_obj_dist_max: 0.5,
            obj_xy_perturbation: 0.2,
            joint_perturbation: 0.5,
            lift_perturbation: 0.1,
            table_top: [0.4, 0.8],
            table_depth: [0.5, 0.7],
            table_width: [0.7, 0.9],
            cube_depth: 0.2,
            max_cube_depth: 0.38,
            edge_margin: 0.06,
            cube_yaw: core::f32::consts::FRAC_PI_4,
            goal_distance: [0.3, 0.4],
            goal_elevation_deg: [45.0, 90.0],
            goal_azimuth: [-core::f32::consts::PI, core::f32::consts::PI],
            max_goal_depth: 0.4,
            drop_below: 0.05,
            displace_limit: 0.45,
            proprio_noise: 0.01,
            object_noise: 0.03,
            depth_noise: 0.1,
            beta: BetaSampling::default(),
            physics: PickPhysics::default(),
        }
    }
}

/// Lowest and highest table tops the HSR's side grasp reaches with room for the goal above
/// (arm lift 0–0.69 m; see [`crate::env::pick::scripted`]).
pub const TABLE_TOP_LIMITS: [f32; 2] = [0.3, 0.85];

impl PickConfig {
    /// Parses and validates a TOML document (missing fields take their defaults).
    ///
    /// # Errors
    /// [`ConfigError`] with the parser's message (line, column, unknown field) or the first
    /// validation failure.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let c: PickConfig = toml::from_str(text).map_err(|e| ConfigError(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// Checks ranges and consistency.
    ///
    /// # Errors
    /// [`ConfigError`] naming the first offending field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        use crate::env::config::{MAX_EPISODE_STEPS, MAX_LEVELS, all_finite, count};
        all_finite(self)?;
        count("episode_steps", self.episode_steps, MAX_EPISODE_STEPS)?;
        count("levels", self.levels, MAX_LEVELS)?;
        count("physics.solver_iterations", self.physics.solver_iterations, 64)?;
        for (name, v) in [
            ("placed_static_radius", self.placed_static_radius),
            ("success_radius", self.success_radius),
            ("success_speed", self.success_speed),
            ("cube_depth", self.cube_depth),
            ("max_cube_depth", self.max_cube_depth),
            ("edge_margin", self.edge_margin),
            ("max_goal_depth", self.max_goal_depth),
            ("displace_limit", self.displace_limit),
            ("physics.cube_size", self.physics.cube_size),
            ("physics.cube_mass", self.physics.cube_mass),
            ("physics.pad_mass", self.physics.pad_mass),
            ("physics.grip_force", self.physics.grip_force),
            ("physics.finger_stiffness", self.physics.finger_stiffness),
            ("physics.contact_hz", self.physics.contact_hz),
            ("physics.allowed_linear_error", self.physics.allowed_linear_error),
        ] {
            positive(name, v)?;
        }
        for (name, v) in [
            ("ee_obj_dist_max", self.ee_obj_dist_max),
            ("obj_xy_perturbation", self.obj_xy_perturbation),
            ("joint_perturbation", self.joint_perturbation),
            ("lift_perturbation", self.lift_perturbation),
            ("cube_yaw", self.cube_yaw),
            ("drop_below", self.drop_below),
            ("proprio_noise", self.proprio_noise),
            ("object_noise", self.object_noise),
            ("depth_noise", self.depth_noise),
            ("grasp.min_force", self.grasp.min_force),
            ("physics.cube_friction", self.physics.cube_friction),
            ("physics.pad_friction", self.physics.pad_friction),
            ("physics.table_friction", self.physics.table_friction),
            ("physics.finger_damping", self.physics.finger_damping),
            ("physics.centring_stiffness", self.physics.centring_stiffness),
            ("physics.centring_damping", self.physics.centring_damping),
        ] {
            non_negative(name, v)?;
        }
        if !(self.grasp.max_angle_deg > 0.0 && self.grasp.max_angle_deg <= 180.0) {
            return Err(ConfigError(format!(
                "grasp.max_angle_deg = {} must be in (0, 180]",
                self.grasp.max_angle_deg
            )));
        }
        ordered("table_top", self.table_top)?;
        ordered("table_depth", self.table_depth)?;
        ordered("table_width", self.table_width)?;
        ordered("goal_distance", self.goal_distance)?;
        ordered("goal_elevation_deg", self.goal_elevation_deg)?;
        ordered("goal_azimuth", self.goal_azimuth)?;
        if self.goal_distance[0] <= 0.0 {
            return Err(ConfigError(format!(
                "goal_distance = {:?} must be > 0",
                self.goal_distance
            )));
        }
        if self.goal_elevation_deg[0] < 0.0 || self.goal_elevation_deg[1] > 90.0 {
            return Err(ConfigError(format!(
                "goal_elevation_deg = {:?} must lie within [0, 90] (goals above the table)",
                self.goal_elevation_deg
            )));
        }
        if self.table_top[0] < TABLE_TOP_LIMITS[0] || self.table_top[1] > TABLE_TOP_LIMITS[1] {
            return Err(ConfigError(format!(
                "table_top = {:?} must lie within {TABLE_TOP_LIMITS:?} m (the HSR's side-grasp reach)",
                self.table_top
            )));
        }
        let inner = 2.0 * self.edge_margin;
        if self.table_depth[0] <= inner || self.table_width[0] <= inner {
            return Err(ConfigError(format!(
                "table_depth {:?} and table_width {:?} must exceed 2 × edge_margin = {inner}",
                self.table_depth, self.table_width
            )));
        }
        if self.max_cube_depth < self.edge_margin || self.max_goal_depth < self.edge_margin {
            return Err(ConfigError(format!(
                "max_cube_depth {} and max_goal_depth {} must be >= edge_margin {}",
                self.max_cube_depth, self.max_goal_depth, self.edge_margin
            )));
        }
        if self.physics.cube_size >= 0.13 {
            return Err(ConfigError(format!(
                "physics.cube_size = {} must be < 0.13 m (the gripper opens 0.137 m)",
                self.physics.cube_size
            )));
        }
        self.beta.validate()
    }

    /// The reward weights in force once training has collected `env_steps` samples.
    pub fn weights_at(&self, env_steps: u64) -> PickRewardWeights {
        let mut w = self.reward;
        for c in due(&self.schedule, env_steps, |c| c.env_steps) {
            let slot = match c.term {
                PickTerm::EeObject => &mut w.ee_object,
                PickTerm::Grasp => &mut w.grasp,
                PickTerm::ObjGoal => &mut w.obj_goal,
                PickTerm::StaticVel => &mut w.static_vel,
                PickTerm::PickSuccess => &mut w.pick_success,
                PickTerm::Termination => &mut w.termination,
                PickTerm::ActionRate => &mut w.action_rate,
                PickTerm::ArmVel => &mut w.arm_vel,
                PickTerm::BaseVel => &mut w.base_vel,
            };
            *slot = c.weight;
        }
        w
    }

    /// The curriculum's difficulty at `level`: 0 at level 0, 1 at the top level (linear).
    pub fn difficulty(&self, level: u32) -> f32 {
        let top = self.levels.saturating_sub(1);
        if top == 0 { 1.0 } else { (level.min(top) as f32 / top as f32).clamp(0.0, 1.0) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        PickConfig::default().validate().unwrap();
    }

    #[test]
    fn term_indices_follow_the_term_names() {
        use crate::env::pick::reward::PICK_TERM_NAMES;
        for (k, name) in PICK_TERM_NAMES.iter().enumerate() {
            let term: PickTerm = serde_json::from_value(serde_json::json!(name)).unwrap();
            assert_eq!(term.index(), k, "{name}");
        }
    }

    #[test]
    fn schedule_applies_by_env_steps() {
        let c = PickConfig::default();
        let at300 = 300 * 4096 * 48;
        assert_eq!(c.weights_at(at300 - 1), c.reward);
        assert_eq!(c.weights_at(at300).arm_vel, -0.1);
        assert_eq!(c.weights_at(at300).action_rate, c.reward.action_rate);
        assert_eq!(c.weights_at(3500 * 4096 * 48).action_rate, -1.0);
        // 300 iterations of a 256-env run: 16× fewer samples than the paper's 300.
        assert_eq!(c.weights_at(300 * 256 * 48), c.reward);
    }

    #[test]
    fn difficulty_is_linear_in_the_level() {
        let c = PickConfig::default();
        assert_eq!(c.difficulty(0), 0.0);
        assert_eq!(c.difficulty(19), 1.0);
        assert_eq!(c.difficulty(40), 1.0);
        assert!((c.difficulty(10) - 10.0 / 19.0).abs() < 1e-6);
    }
}
