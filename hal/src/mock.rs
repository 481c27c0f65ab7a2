//! [`MockRobot`]: records every command, returns scripted sensor values, fails on demand.
//! For unit tests of code generic over the device traits.

use crate::device::{
    ArmDrive, BaseDrive, DepthCamera, EStop, GripperDrive, JointSensor, OdometrySensor, Poll,
};
use crate::error::{ErrorKind, ErrorType};
use crate::types::{ArmPose, JointState, Odometry, Stamped, Twist};
use crate::units::Instant;
use ramm_core::action::Gripper;
use std::vec::Vec;

/// One recorded call.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Recorded {
    /// `set_twist`.
    Twist(Twist),
    /// `set_arm_targets`.
    Arm(ArmPose),
    /// `set_gripper`.
    Gripper(Gripper),
    /// `engage`.
    EStop,
    /// `poll`.
    Poll,
}

/// The mock's error: just a kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MockError(pub ErrorKind);

impl crate::error::Error for MockError {
    fn kind(&self) -> ErrorKind {
        self.0
    }
}

impl core::fmt::Display for MockError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "mock robot: {}", self.0)
    }
}

impl std::error::Error for MockError {}

/// A scriptable robot.
#[derive(Debug, Default)]
pub struct MockRobot {
    /// Every call, in order, with its `now`.
    pub log: Vec<(Instant, Recorded)>,
    /// What [`JointSensor::joint_state`] returns.
    pub joints: Option<Stamped<JointState>>,
    /// What [`OdometrySensor::odometry`] returns.
    pub odom: Option<Stamped<Odometry>>,
    /// What [`DepthCamera::depth_frame`] copies, and its stamp.
    pub depth: Option<(Vec<f32>, Instant)>,
    /// What [`EStop::engaged`] returns.
    pub estop: bool,
    /// The next this-many calls fail with this kind.
    pub fail: Option<(u32, ErrorKind)>,
}

impl MockRobot {
    /// A robot with nothing scripted.
    pub fn new() -> Self {
        Self::default()
    }

    /// The recorded twists, in order.
    pub fn twists(&self) -> Vec<Twist> {
        self.log
            .iter()
            .filter_map(|(_, r)| match r {
                Recorded::Twist(t) => Some(*t),
                _ => None,
            })
            .collect()
    }

    /// The recorded arm targets, in order.
    pub fn arm_targets(&self) -> Vec<ArmPose> {
        self.log
            .iter()
            .filter_map(|(_, r)| match r {
                Recorded::Arm(a) => Some(*a),
                _ => None,
            })
            .collect()
    }

    fn call(&mut self, now: Instant, r: Option<Recorded>) -> Result<(), MockError> {
        if let Some((n, kind)) = self.fail {
            self.fail = if n > 1 { Some((n - 1, kind)) } else { None };
            return Err(MockError(kind));
        }
        if let Some(r) = r {
            self.log.push((now, r));
        }
        Ok(())
    }
}

impl ErrorType for MockRobot {
    type Error = MockError;
}

impl BaseDrive for MockRobot {
    fn set_twist(&mut self, now: Instant, twist: &Twist) -> Result<(), MockError> {
        self.call(now, Some(Recorded::Twist(*twist)))
    }
}

impl ArmDrive for MockRobot {
    fn set_arm_targets(&mut self, now: Instant, targets: &ArmPose) -> Result<(), MockError> {
        self.call(now, Some(Recorded::Arm(*targets)))
    }
}

impl GripperDrive for MockRobot {
    fn set_gripper(&mut self, now: Instant, command: Gripper) -> Result<(), MockError> {
        self.call(now, Some(Recorded::Gripper(command)))
    }
}

impl JointSensor for MockRobot {
    fn joint_state(&mut self) -> Result<Option<Stamped<JointState>>, MockError> {
        Ok(self.joints)
    }
}

impl OdometrySensor for MockRobot {
    fn odometry(&mut self) -> Result<Option<Stamped<Odometry>>, MockError> {
        Ok(self.odom)
    }
}

impl DepthCamera for MockRobot {
    fn depth_frame(&mut self, out: &mut [f32]) -> Result<Option<Instant>, MockError> {
        match &self.depth {
            Some((d, t)) if d.len() == out.len() => {
                out.copy_from_slice(d);
                Ok(Some(*t))
            }
            Some(_) => Err(MockError(ErrorKind::Unsupported)),
            None => Ok(None),
        }
    }
}

impl EStop for MockRobot {
    fn engaged(&mut self) -> Result<bool, MockError> {
        Ok(self.estop)
    }
    fn engage(&mut self, now: Instant) -> Result<(), MockError> {
        self.estop = true;
        self.call(now, Some(Recorded::EStop))
    }
}

impl Poll for MockRobot {
    fn poll(&mut self, now: Instant) -> Result<(), MockError> {
        self.call(now, Some(Recorded::Poll))
    }
}
