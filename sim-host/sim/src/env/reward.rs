//! The navigation reward, term by term (the paper's reward table).
//!
//! `r_t = Δt · Σ_i w_i · r_i`. Two choices the paper leaves open, made deliberately here:
//!
//! - **"EE shaped" sign.** The table prints `‖p_ee,t − g‖ − ‖p_ee,t−1 − g‖` with a *positive*
//!   weight 10, which rewards moving *away* from the goal. We use the negation,
//!   `‖p_ee,t−1 − g‖ − ‖p_ee,t − g‖` (distance covered towards the goal this step), so that the
//!   weight 10 rewards progress; a policy trained on the printed sign learns to flee the goal.
//! - **Δt.** The paper states "simulation dt = 8.33e-3" (1/120 s), but IsaacLab's reward manager
//!   multiplies by the env step (`sim.dt × decimation` = 1/30 s here). We default to the control
//!   period 1/30 s ([`NavConfig::reward_dt_is_control_period`](super::config::NavConfig)); the
//!   other choice scales every return by ¼ and is one config switch away.
//!
//! "Termination" and "padded alive" apply to *failure* terminations (a collision); success also
//! ends the episode but earns the goal bonus instead. Time-outs are truncations, not terminations.

use super::config::NavRewardWeights;

/// Number of navigation reward terms.
pub const NAV_TERMS: usize = 11;

/// Names of the terms, in [`NavTerms`] order (for logs and plots).
pub const NAV_TERM_NAMES: [&str; NAV_TERMS] = [
    "ee_goal",
    "ee_shaped",
    "termination",
    "alive",
    "padded_alive",
    "action_rate",
    "arm_vel",
    "arm_acc",
    "base_vel",
    "base_acc",
    "ee_acc",
];

/// What one step's reward is computed from.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NavStepFacts {
    /// `‖p_ee,t − g‖` after the step.
    pub ee_dist: f32,
    /// `‖p_ee,t−1 − g‖` before the step.
    pub ee_dist_prev: f32,
    /// The episode ended in a collision.
    pub failed: bool,
    /// The episode ended in success (EE within the success radius).
    pub succeeded: bool,
    /// Steps left until the time-out when the episode ended (`T − t`).
    pub steps_left: u32,
    /// `‖a_t − a_{t−1}‖`.
    pub action_rate: f32,
    /// `‖q̇_arm‖`.
    pub arm_vel: f32,
    /// `‖q̈_arm‖`.
    pub arm_acc: f32,
    /// `‖v_base‖`.
    pub base_vel: f32,
    /// `‖v̇_base‖`.
    pub base_acc: f32,
    /// `‖v̇_ee‖`.
    pub ee_acc: f32,
}

/// The weighted, Δt-scaled terms of one step; their sum is the reward.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NavTerms(pub [f32; NAV_TERMS]);

impl NavTerms {
    /// The reward: the sum of the terms, in order.
    pub fn total(&self) -> f32 {
        self.0.iter().sum()
    }
}

/// The reward terms of one step with weights `w` and time step `dt`.
pub fn nav_terms(w: &NavRewardWeights, f: &NavStepFacts, success_radius: f32, dt: f32) -> NavTerms {
    let ind = |b: bool| if b { 1.0 } else { 0.0 };
    let raw = [
        (w.ee_goal, 15.0 * ind(f.ee_dist < success_radius)),
        (w.ee_shaped, f.ee_dist_prev - f.ee_dist),
        (w.termination, ind(f.failed)),
        (w.alive, ind(!f.failed && !f.succeeded)),
        (w.padded_alive, ind(f.failed) * f.steps_left as f32),
        (w.action_rate, f.action_rate),
        (w.arm_vel, f.arm_vel),
        (w.arm_acc, f.arm_acc),
        (w.base_vel, f.base_vel),
        (w.base_acc, f.base_acc),
        (w.ee_acc, f.ee_acc),
    ];
    NavTerms(raw.map(|(wi, ri)| dt * wi * ri))
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f32 = 1.0 / 30.0;

    fn term(t: &NavTerms, name: &str) -> f32 {
        t.0[NAV_TERM_NAMES.iter().position(|n| *n == name).unwrap()]
    }

    #[test]
    fn progress_towards_the_goal_is_rewarded() {
        let w = NavRewardWeights::default();
        let f = NavStepFacts { ee_dist: 1.0, ee_dist_prev: 1.1, ..Default::default() };
        let t = nav_terms(&w, &f, 0.15, DT);
        assert!((term(&t, "ee_shaped") - DT * 10.0 * 0.1).abs() < 1e-7);
        let away = NavStepFacts { ee_dist: 1.1, ee_dist_prev: 1.0, ..Default::default() };
        assert!(term(&nav_terms(&w, &away, 0.15, DT), "ee_shaped") < 0.0);
    }

    #[test]
    fn goal_bonus_inside_the_radius_only() {
        let w = NavRewardWeights::default();
        let inside =
            NavStepFacts { ee_dist: 0.1, ee_dist_prev: 0.2, succeeded: true, ..Default::default() };
        assert!((term(&nav_terms(&w, &inside, 0.15, DT), "ee_goal") - DT * 150.0).abs() < 1e-5);
        let outside = NavStepFacts { ee_dist: 0.2, ee_dist_prev: 0.3, ..Default::default() };
        assert_eq!(term(&nav_terms(&w, &outside, 0.15, DT), "ee_goal"), 0.0);
    }

    #[test]
    fn failure_pays_termination_and_the_padded_alive_penalty() {
        let w = NavRewardWeights::default();
        let f = NavStepFacts {
            ee_dist: 1.0,
            ee_dist_prev: 1.0,
            failed: true,
            steps_left: 100,
            ..Default::default()
        };
        let t = nav_terms(&w, &f, 0.15, DT);
        assert!((term(&t, "termination") - DT * -5.0).abs() < 1e-7);
        assert!((term(&t, "padded_alive") - DT * -0.03 * 100.0).abs() < 1e-6);
        assert_eq!(term(&t, "alive"), 0.0);
        let alive = nav_terms(
            &w,
            &NavStepFacts { ee_dist: 1.0, ee_dist_prev: 1.0, ..Default::default() },
            0.15,
            DT,
        );
        assert!((term(&alive, "alive") - DT * -0.03).abs() < 1e-8);
        assert_eq!(term(&alive, "padded_alive"), 0.0);
    }

    #[test]
    fn penalties_scale_with_their_magnitudes() {
        let w = NavRewardWeights::default();
        let f = NavStepFacts {
            ee_dist: 1.0,
            ee_dist_prev: 1.0,
            action_rate: 2.0,
            arm_vel: 1.0,
            arm_acc: 10.0,
            base_vel: 0.5,
            base_acc: 3.0,
            ee_acc: 4.0,
            ..Default::default()
        };
        let t = nav_terms(&w, &f, 0.15, DT);
        for (name, want) in [
            ("action_rate", -5e-5 * 2.0),
            ("arm_vel", -2.5e-4),
            ("arm_acc", -2.5e-5 * 10.0),
            ("base_vel", -5e-4 * 0.5),
            ("base_acc", -1e-4 * 3.0),
            ("ee_acc", -5e-4 * 4.0),
        ] {
            assert!((term(&t, name) - DT * want).abs() < 1e-9, "{name}");
        }
        assert!((t.total() - t.0.iter().sum::<f32>()).abs() < 1e-9);
    }
}
