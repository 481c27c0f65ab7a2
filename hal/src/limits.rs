//! HSR (hsrb4s) limits the HAL enforces, from `hsr_facts.yaml`.
//!
//! | limit | value | source (`hsr_facts.yaml`) |
//! |---|---|---|
//! | base command `|vx|`, `|vy|`, `|ωz|` | 0.5 m/s, 0.5 m/s, 0.5 rad/s | `base.velocity_limits.authors_isaaclab_cmd_scale` |
//! | base acceleration | 1.6 m/s², 1.6 m/s², 3.0 rad/s² | `robot_controller_accel` (41.7 rad/s² × 0.04 m wheel ≈ 1.67 m/s²) |
//! | arm joint positions | lift [0, 0.69] m, flex [−2.62, 0], roll [−2.09, 3.84], wrist flex [−1.92, 1.22], wrist roll [−1.92, 3.67] rad | `joints.*.limit` (URDF) |
//! | arm joint velocities | 0.2 m/s, 1.2, 2.0, 1.5, 1.5 rad/s | `joints.*.limit.velocity` (URDF) |
//! | hand motor | [−0.798, 1.24] rad, 1.0 rad/s | `joints.hand_motor_joint.limit` |
//! | yaw rate the drive accepts | 1.8 rad/s | `robot_controller.yaw_velocity_limit` |
//!
//! The base and arm numbers are those of [`ramm_core::action::HSR`], the core's post-processing
//! limits: the HAL checks the same envelope independently, after the policy.

use crate::types::{ArmPose, ArmRates, Twist};
use crate::units::{Metres, MetresPerSecond, Radians, RadiansPerSecond};
use ramm_core::action::{ActionLimits, HSR as CORE};
use ramm_core::obs::ARM_JOINTS;

/// The envelope the safety layer holds every command to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HsrLimits {
    /// Largest commanded `|vx|, |vy|, |ωz|`.
    pub base_speed: Twist,
    /// Largest change of the commanded twist per second (m/s², m/s², rad/s²).
    pub base_accel: [f32; 3],
    /// Lower arm joint limits.
    pub joint_lower: ArmPose,
    /// Upper arm joint limits.
    pub joint_upper: ArmPose,
    /// Arm joint velocity limits.
    pub joint_velocity: ArmRates,
    /// Lower hand motor limit.
    pub hand_lower: Radians,
    /// Upper hand motor limit (fully open).
    pub hand_upper: Radians,
    /// Largest distance between an arm target and the measured joint position (the core's
    /// relative targets stay within `arm_scale` = 0.1 of it; twice that is allowed).
    pub arm_lead: ArmRates,
}

const fn pose(q: [f32; ARM_JOINTS]) -> ArmPose {
    ArmPose {
        lift: Metres(q[0]),
        flex: Radians(q[1]),
        roll: Radians(q[2]),
        wrist_flex: Radians(q[3]),
        wrist_roll: Radians(q[4]),
    }
}

const fn rates(q: [f32; ARM_JOINTS]) -> ArmRates {
    ArmRates {
        lift: MetresPerSecond(q[0]),
        flex: RadiansPerSecond(q[1]),
        roll: RadiansPerSecond(q[2]),
        wrist_flex: RadiansPerSecond(q[3]),
        wrist_roll: RadiansPerSecond(q[4]),
    }
}

impl HsrLimits {
    /// The HAL envelope around a core [`ActionLimits`].
    pub const fn from_core(l: &ActionLimits) -> Self {
        let lead = 2.0 * l.arm_scale;
        Self {
            base_speed: Twist {
                vx: MetresPerSecond(l.base_scale[0]),
                vy: MetresPerSecond(l.base_scale[1]),
                wz: RadiansPerSecond(l.base_scale[2]),
            },
            base_accel: l.base_accel,
            joint_lower: pose(l.joint_lower),
            joint_upper: pose(l.joint_upper),
            joint_velocity: rates(l.joint_velocity),
            hand_lower: Radians(-0.798),
            hand_upper: Radians(1.24),
            arm_lead: rates([lead; ARM_JOINTS]),
        }
    }
}

/// The Toyota HSR.
pub const HSR: HsrLimits = HsrLimits::from_core(&CORE);

/// Yaw rate the HSR's base controller accepts at most (rad/s).
pub const HSR_YAW_RATE_MAX: f32 = 1.8;
