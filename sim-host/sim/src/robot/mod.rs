//! The simulated Toyota HSR (hsrb4s): forward kinematics from the URDF, link collision
//! primitives, and kinematic base, arm and gripper models.
//!
//! | module | owns |
//! |---|---|
//! | [`hsr`] | every HSR number used here, each with its `hsr_facts.yaml` source |
//! | [`kinematics`] | [`forward`]: joint values → poses of every [`Link`] in base_link; gripper width |
//! | [`collision`] | [`RobotBody`]: link-frame shapes → world [`Primitive`](crate::geometry::Primitive)s |
//! | [`base`] | [`Base`]: holonomic body-twist integration with acceleration and velocity limits |
//! | [`arm`] | [`ArmServo`]: first-order, velocity-limited position servos, torso mimic |
//! | [`gripper`] | [`Hand`]: the hand motor as a servoed scalar, binary open/close |
//!
//! [`Robot`] bundles the three models and advances them by one 120 Hz substep
//! ([`SUBSTEP_DT`]; [`SUBSTEPS`] per 30 Hz control step) under a
//! [`ramm_core::action::Setpoint`]. Joint, velocity and acceleration limits come from
//! [`ramm_core::action::HSR`], the same numbers the action post-processing uses.
//!
//! ```
//! use ramm_sim::robot::{LinkPoses, Robot, RobotBody, SUBSTEPS, forward};
//! use ramm_core::action::{Gripper, Setpoint};
//!
//! let mut robot = Robot::new();
//! let body = RobotBody::hsr();
//! let mut links = LinkPoses::new();
//! let mut prims = Vec::with_capacity(RobotBody::COUNT);
//! let sp = Setpoint { base_twist: [0.5, 0.0, 0.0], arm_targets: [0.3, -1.0, 0.0, 0.0, 0.0], gripper: Gripper::Hold };
//! for _ in 0..SUBSTEPS {
//!     robot.substep(&sp);
//!     forward(&robot.joints(), &mut links);
//!     prims.clear();
//!     body.append_world(&robot.base.world_pose(), &links, &mut prims); // then collide
//! }
//! assert!(robot.base.planar().x > 0.0);
//! ```

pub mod arm;
pub mod base;
pub mod collision;
pub mod gripper;
pub mod hsr;
pub mod kinematics;

pub use arm::ArmServo;
pub use base::{Base, Planar};
pub use collision::{LinkShape, RobotBody};
pub use gripper::Hand;
pub use kinematics::{
    ArmJoints, Link, LinkPoses, forward, hand_motor_for_width, opening_width, pose_to_array,
};

use ramm_core::action::Setpoint;
use ramm_core::obs::RobotState;

/// Control rate of the policy (Hz).
pub const CONTROL_HZ: u32 = 30;
/// Simulation substeps per control step.
pub const SUBSTEPS: u32 = 4;
/// Substep length (s): 1/120.
pub const SUBSTEP_DT: f32 = 1.0 / (CONTROL_HZ * SUBSTEPS) as f32;

const _: () = assert!(SUBSTEP_DT < hsr::HAND_TAU, "servo lag must span several substeps");

/// The whole robot: base, arm and hand.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Robot {
    /// The mobile base.
    pub base: Base,
    /// The arm servos.
    pub arm: ArmServo,
    /// The hand motor.
    pub hand: Hand,
}

impl Robot {
    /// At the world origin, at rest, arm at 0, hand open.
    pub const fn new() -> Self {
        Self { base: Base::new(), arm: ArmServo::new(), hand: Hand::new() }
    }

    /// Advances every model by one [`SUBSTEP_DT`] under `sp`.
    pub fn substep(&mut self, sp: &Setpoint) {
        self.step_dt(sp, SUBSTEP_DT);
    }

    /// Advances every model by `dt` seconds under `sp`.
    pub fn step_dt(&mut self, sp: &Setpoint, dt: f32) {
        self.base.step(&sp.base_twist, dt);
        self.arm.step(&sp.arm_targets, dt);
        self.hand.step(sp.gripper, dt);
    }

    /// The joint configuration for [`forward`].
    pub fn joints(&self) -> ArmJoints {
        ArmJoints::new(*self.arm.positions(), self.hand.angle())
    }

    /// The measured robot state in `ramm_core`'s layout: odometry pose and body twist, arm
    /// joint positions and velocities, and the end effector ([`Link::EeTcp`]) in base_link from
    /// `links` (which must be [`forward`] of [`Robot::joints`]).
    pub fn state(&self, links: &LinkPoses) -> RobotState {
        RobotState {
            base_pose: self.base.odometry_pose(),
            base_vel: self.base.odometry_twist(),
            joint_pos: *self.arm.positions(),
            joint_vel: *self.arm.velocities(),
            ee_pose: pose_to_array(links.ee_tcp()),
        }
    }
}
