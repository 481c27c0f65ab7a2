//! What devices take and give: twists, arm poses, joint states, odometry, stamped samples.

use crate::kinematics;
use crate::units::{Instant, Metres, MetresPerSecond, Radians, RadiansPerSecond};
use ramm_core::obs::{ARM_JOINTS, RobotState};

/// A body twist of the base: `(vx, vy)` in the base frame and the yaw rate.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    /// Forward speed.
    pub vx: MetresPerSecond,
    /// Leftward speed.
    pub vy: MetresPerSecond,
    /// Yaw rate (counter-clockwise positive).
    pub wz: RadiansPerSecond,
}

impl Twist {
    /// Standing still.
    pub const ZERO: Twist =
        Twist { vx: MetresPerSecond(0.0), vy: MetresPerSecond(0.0), wz: RadiansPerSecond(0.0) };

    /// From `ramm-core`'s `[vx, vy, ωz]`.
    pub const fn from_array(v: [f32; 3]) -> Self {
        Self { vx: MetresPerSecond(v[0]), vy: MetresPerSecond(v[1]), wz: RadiansPerSecond(v[2]) }
    }
    /// As `ramm-core`'s `[vx, vy, ωz]`.
    pub const fn to_array(&self) -> [f32; 3] {
        [self.vx.0, self.vy.0, self.wz.0]
    }
    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
    /// Whether every component is exactly zero.
    pub fn is_zero(&self) -> bool {
        self.to_array().iter().all(|&v| v == 0.0)
    }
}

/// Positions of the five arm joints in `ramm-core`'s order (lift, flex, roll, wrist flex, wrist
/// roll): targets when commanded, measurements when sensed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ArmPose {
    /// `arm_lift_joint` (prismatic).
    pub lift: Metres,
    /// `arm_flex_joint`.
    pub flex: Radians,
    /// `arm_roll_joint`.
    pub roll: Radians,
    /// `wrist_flex_joint`.
    pub wrist_flex: Radians,
    /// `wrist_roll_joint`.
    pub wrist_roll: Radians,
}

impl ArmPose {
    /// From `ramm-core`'s joint array.
    pub const fn from_array(q: [f32; ARM_JOINTS]) -> Self {
        Self {
            lift: Metres(q[0]),
            flex: Radians(q[1]),
            roll: Radians(q[2]),
            wrist_flex: Radians(q[3]),
            wrist_roll: Radians(q[4]),
        }
    }
    /// As `ramm-core`'s joint array.
    pub const fn to_array(&self) -> [f32; ARM_JOINTS] {
        [self.lift.0, self.flex.0, self.roll.0, self.wrist_flex.0, self.wrist_roll.0]
    }
    /// Whether every joint is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}

/// Velocities of the five arm joints, in [`ArmPose`]'s order.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ArmRates {
    /// Lift speed.
    pub lift: MetresPerSecond,
    /// Flex rate.
    pub flex: RadiansPerSecond,
    /// Roll rate.
    pub roll: RadiansPerSecond,
    /// Wrist flex rate.
    pub wrist_flex: RadiansPerSecond,
    /// Wrist roll rate.
    pub wrist_roll: RadiansPerSecond,
}

impl ArmRates {
    /// From `ramm-core`'s joint array.
    pub const fn from_array(v: [f32; ARM_JOINTS]) -> Self {
        Self {
            lift: MetresPerSecond(v[0]),
            flex: RadiansPerSecond(v[1]),
            roll: RadiansPerSecond(v[2]),
            wrist_flex: RadiansPerSecond(v[3]),
            wrist_roll: RadiansPerSecond(v[4]),
        }
    }
    /// As `ramm-core`'s joint array.
    pub const fn to_array(&self) -> [f32; ARM_JOINTS] {
        [self.lift.0, self.flex.0, self.roll.0, self.wrist_flex.0, self.wrist_roll.0]
    }
}

/// One measurement of the arm and the hand.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointState {
    /// Arm joint positions.
    pub position: ArmPose,
    /// Arm joint velocities.
    pub velocity: ArmRates,
    /// Hand motor angle (1.24 = fully open).
    pub hand: Radians,
    /// Hand motor rate.
    pub hand_velocity: RadiansPerSecond,
}

impl JointState {
    /// Whether every value is finite.
    pub fn is_finite(&self) -> bool {
        self.position.is_finite()
            && self.velocity.to_array().iter().all(|v| v.is_finite())
            && self.hand.is_finite()
            && self.hand_velocity.is_finite()
    }
}

/// Planar odometry of the base: pose in the odometry frame and body twist.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Odometry {
    /// x in the odometry frame.
    pub x: Metres,
    /// y in the odometry frame.
    pub y: Metres,
    /// Heading in `[−π, π]`.
    pub yaw: Radians,
    /// Body twist.
    pub twist: Twist,
}

/// Wraps an angle into `[−π, π)`.
pub fn wrap_angle(a: f32) -> f32 {
    let tau = 2.0 * core::f32::consts::PI;
    let r = libm::fmodf(a + core::f32::consts::PI, tau);
    (if r < 0.0 { r + tau } else { r }) - core::f32::consts::PI
}

impl Odometry {
    /// This pose expressed in the frame of `origin` (the episode's start pose); the twist is
    /// body-frame and unchanged.
    pub fn relative_to(&self, origin: &Odometry) -> Odometry {
        let (s, c) = libm::sincosf(origin.yaw.0);
        let (dx, dy) = (self.x.0 - origin.x.0, self.y.0 - origin.y.0);
        Odometry {
            x: Metres(c * dx + s * dy),
            y: Metres(-s * dx + c * dy),
            yaw: Radians(wrap_angle(self.yaw.0 - origin.yaw.0)),
            twist: self.twist,
        }
    }

    /// `[x, y, z, qw, qx, qy, qz]` (the layout of [`RobotState::base_pose`]).
    pub fn base_pose(&self) -> [f32; 7] {
        let (s, c) = libm::sincosf(0.5 * self.yaw.0);
        [self.x.0, self.y.0, 0.0, c, 0.0, 0.0, s]
    }

    /// `[vx, vy, vz, ωx, ωy, ωz]` (the layout of [`RobotState::base_vel`]).
    pub fn base_vel(&self) -> [f32; 6] {
        [self.twist.vx.0, self.twist.vy.0, 0.0, 0.0, 0.0, self.twist.wz.0]
    }

    /// Whether every value is finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.yaw.is_finite() && self.twist.is_finite()
    }
}

/// A sample and when it was measured (or, for CAN, completely received).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stamped<T> {
    /// When.
    pub stamp: Instant,
    /// What.
    pub value: T,
}

impl<T> Stamped<T> {
    /// `value` at `stamp`.
    pub const fn new(stamp: Instant, value: T) -> Self {
        Self { stamp, value }
    }
}

/// The core's robot state from a joint measurement and odometry (already in the episode frame):
/// the end-effector pose comes from [`kinematics::ee_pose`].
pub fn robot_state(joints: &JointState, odom: &Odometry) -> RobotState {
    let q = joints.position.to_array();
    RobotState {
        base_pose: odom.base_pose(),
        base_vel: odom.base_vel(),
        joint_pos: q,
        joint_vel: joints.velocity.to_array(),
        ee_pose: kinematics::ee_pose(&q),
    }
}
