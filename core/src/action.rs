//! Action post-processing: from the policy's raw output to a bounded robot command.
//!
//! The raw action is `[vx, vy, wz, Δq_lift, Δq_flex, Δq_roll, Δq_wflex, Δq_wroll (, gripper)]`,
//! each nominally in `[−1, 1]`. Post-processing, identical in the simulator and on the robot:
//!
//! 1. sanitise: NaN → 0, then clamp to `[−1, 1]`;
//! 2. base twist = raw · `base_scale` (±0.5 m/s, ±0.5 rad/s, the authors' command scale), then
//!    rate-limited by `base_accel · dt` against the previous command;
//! 3. arm targets are **relative**: `q_target = q_measured + arm_scale · raw` (`arm_scale` =
//!    0.1 rad or m, the authors' `RelativeJointPositionAction` scale), clamped to the URDF joint
//!    limits, then rate-limited by the URDF velocity limit · `dt` against the previous target;
//! 4. gripper (pick only): raw > 0 → open, else close.
//!
//! Numbers from `hsr_facts.yaml` (URDF limits; authors' IsaacLab action scales; wheel
//! acceleration 41.7 rad/s² × 0.04 m ≈ 1.67 m/s² from the HSR controller configuration).

use crate::obs::{ARM_JOINTS, BASE_ACTIONS};

/// Gripper command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Gripper {
    /// Keep the current state (navigation, and every safe command).
    Hold,
    /// Open fully.
    Open,
    /// Close (force-limited by the hand).
    Close,
}

/// Kinematic limits and action scales of the robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActionLimits {
    /// Command scale of `(vx, vy, wz)` for a raw action of 1 (m/s, m/s, rad/s).
    pub base_scale: [f32; BASE_ACTIONS],
    /// Largest change of the commanded twist per second (m/s², m/s², rad/s²).
    pub base_accel: [f32; BASE_ACTIONS],
    /// Arm target offset for a raw action of 1 (m for the lift, rad otherwise).
    pub arm_scale: f32,
    /// Lower joint limits (lift, flex, roll, wrist flex, wrist roll).
    pub joint_lower: [f32; ARM_JOINTS],
    /// Upper joint limits.
    pub joint_upper: [f32; ARM_JOINTS],
    /// Joint velocity limits (m/s, rad/s).
    pub joint_velocity: [f32; ARM_JOINTS],
}

/// The Toyota HSR (hsrb4s): URDF limits of arm_lift, arm_flex, arm_roll, wrist_flex, wrist_roll.
pub const HSR: ActionLimits = ActionLimits {
    base_scale: [0.5, 0.5, 0.5],
    base_accel: [1.6, 1.6, 3.0],
    arm_scale: 0.1,
    joint_lower: [0.0, -2.62, -2.09, -1.92, -1.92],
    joint_upper: [0.69, 0.0, 3.84, 1.22, 3.67],
    joint_velocity: [0.2, 1.2, 2.0, 1.5, 1.5],
};

/// A bounded command for the base, the arm and the gripper.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setpoint {
    /// Body twist `(vx, vy, wz)`.
    pub base_twist: [f32; BASE_ACTIONS],
    /// Absolute arm joint position targets.
    pub arm_targets: [f32; ARM_JOINTS],
    /// Gripper.
    pub gripper: Gripper,
}

/// Clamps `x` into `[lo, hi]`, NaN → `lo.max(0).min(hi)` — branch-free.
#[inline]
fn clamp(x: f32, lo: f32, hi: f32) -> f32 {
    let x = if x.is_nan() { 0.0 } else { x };
    x.max(lo).min(hi)
}

/// Stage 1 of post-processing for one raw action entry: NaN → 0, then clamped to `[−1, 1]`.
/// Everything the robot does with an action depends on it only through this value, so it is
/// also what an imitation label is clipped to.
#[inline]
pub fn sanitise(x: f32) -> f32 {
    clamp(x, -1.0, 1.0)
}

/// Stateful post-processor (it remembers the previous command for the rate limits).
#[derive(Clone, Copy, Debug)]
pub struct Postprocessor {
    limits: ActionLimits,
    prev: Option<Setpoint>,
}

impl Postprocessor {
    /// A post-processor with `limits` and no history.
    pub const fn new(limits: ActionLimits) -> Self {
        Self { limits, prev: None }
    }

    /// The limits.
    pub fn limits(&self) -> &ActionLimits {
        &self.limits
    }

    /// Forgets the previous command (episode start); the next rate limit starts from rest at the
    /// measured joint positions.
    pub fn reset(&mut self) {
        self.prev = None;
    }

    /// The previous command, if any.
    pub fn previous(&self) -> Option<&Setpoint> {
        self.prev.as_ref()
    }

    /// Maps a raw action to a bounded setpoint, `dt` seconds after the previous one.
    ///
    /// `raw` has 8 (navigation) or 9 (pick) entries; missing entries read as 0, extra ones are
    /// ignored. `joint_pos` must be finite (the control loop guarantees it).
    pub fn apply(&mut self, raw: &[f32], joint_pos: &[f32; ARM_JOINTS], dt: f32) -> Setpoint {
        let l = &self.limits;
        let r = |i: usize| sanitise(raw.get(i).copied().unwrap_or(0.0));
        let prev_twist = self.prev.map_or([0.0; BASE_ACTIONS], |p| p.base_twist);
        let prev_targets = self.prev.map_or(*joint_pos, |p| p.arm_targets);
        let mut twist = [0.0; BASE_ACTIONS];
        for (i, t) in twist.iter_mut().enumerate() {
            let want = r(i) * l.base_scale.get(i).copied().unwrap_or(0.0);
            let step = l.base_accel.get(i).copied().unwrap_or(0.0) * dt;
            let prev = prev_twist.get(i).copied().unwrap_or(0.0);
            *t = clamp(want, prev - step, prev + step);
        }
        let mut targets = [0.0; ARM_JOINTS];
        for (j, t) in targets.iter_mut().enumerate() {
            let q = joint_pos.get(j).copied().unwrap_or(0.0);
            let lo = l.joint_lower.get(j).copied().unwrap_or(0.0);
            let hi = l.joint_upper.get(j).copied().unwrap_or(0.0);
            let want = clamp(q + l.arm_scale * r(BASE_ACTIONS + j), lo, hi);
            let step = l.joint_velocity.get(j).copied().unwrap_or(0.0) * dt;
            let prev = prev_targets.get(j).copied().unwrap_or(q);
            *t = clamp(clamp(want, prev - step, prev + step), lo, hi);
        }
        let gripper = match raw.get(BASE_ACTIONS + ARM_JOINTS) {
            None => Gripper::Hold,
            Some(&g) if g > 0.0 => Gripper::Open,
            Some(_) => Gripper::Close,
        };
        let s = Setpoint { base_twist: twist, arm_targets: targets, gripper };
        self.prev = Some(s);
        s
    }

    /// The safe command: zero base twist, arm held at the last commanded targets (or at
    /// `hold_at` when nothing was commanded yet, or when `hold_at` is given explicitly), gripper
    /// held. The history is updated so the next policy command ramps up from rest.
    pub fn safe(&mut self, hold_at: Option<&[f32; ARM_JOINTS]>) -> Setpoint {
        let targets = match (hold_at, self.prev) {
            (Some(q), _) => *q,
            (None, Some(p)) => p.arm_targets,
            (None, None) => [0.0; ARM_JOINTS],
        };
        let s = Setpoint {
            base_twist: [0.0; BASE_ACTIONS],
            arm_targets: targets,
            gripper: Gripper::Hold,
        };
        self.prev = Some(s);
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f32 = 1.0 / 30.0;
    const Q0: [f32; ARM_JOINTS] = [0.3, -1.57, 0.0, 0.0, 0.0];

    #[test]
    fn full_forward_saturates_and_ramps() {
        let mut p = Postprocessor::new(HSR);
        let s = p.apply(&[1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0], &Q0, DT);
        assert!((s.base_twist[0] - 1.6 * DT).abs() < 1e-6, "accel-limited from rest");
        assert!((s.base_twist[2] + 3.0 * DT).abs() < 1e-6);
        for _ in 0..30 {
            p.apply(&[1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0], &Q0, DT);
        }
        let s = p.apply(&[5.0, 0.0, -5.0, 0.0, 0.0, 0.0, 0.0, 0.0], &Q0, DT);
        assert_eq!(s.base_twist, [0.5, 0.0, -0.5], "clamped to the command scale");
    }

    #[test]
    fn arm_targets_are_relative_clamped_and_rate_limited() {
        let mut p = Postprocessor::new(HSR);
        let s = p.apply(&[0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0], &Q0, DT);
        // lift: +0.1 wanted, velocity limit 0.2 m/s → 0.2/30 per tick.
        assert!((s.arm_targets[0] - (0.3 + 0.2 * DT)).abs() < 1e-6);
        // flex: +0.1 wanted, limit 1.2 rad/s → 0.04 per tick.
        assert!((s.arm_targets[1] - (-1.57 + 1.2 * DT)).abs() < 1e-6);
        let at_limit = [0.69, 0.0, 3.84, 1.22, 3.67];
        let mut p = Postprocessor::new(HSR);
        let s = p.apply(&[0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0], &at_limit, DT);
        assert_eq!(s.arm_targets, at_limit, "never beyond the URDF limits");
    }

    #[test]
    fn nan_actions_are_zero_and_gripper_follows_sign() {
        let mut p = Postprocessor::new(HSR);
        let s = p.apply(&[f32::NAN; 9], &Q0, DT);
        assert_eq!(s.base_twist, [0.0; 3]);
        assert_eq!(s.arm_targets, Q0);
        assert_eq!(s.gripper, Gripper::Close);
        let s = p.apply(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3], &Q0, DT);
        assert_eq!(s.gripper, Gripper::Open);
        let s = p.apply(&[0.0; 8], &Q0, DT);
        assert_eq!(s.gripper, Gripper::Hold, "navigation has no gripper action");
    }

    #[test]
    fn safe_command_stops_and_holds() {
        let mut p = Postprocessor::new(HSR);
        let moving = p.apply(&[1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0], &Q0, DT);
        let s = p.safe(None);
        assert_eq!(s.base_twist, [0.0; 3]);
        assert_eq!(s.arm_targets, moving.arm_targets);
        assert_eq!(s.gripper, Gripper::Hold);
    }
}
