//! The device traits: small, fallible, one concern each.
//!
//! | trait | what | implemented by |
//! |---|---|---|
//! | [`BaseDrive`] | body twist of the base | [`HsrCan`](crate::can::HsrCan), [`SimBackend`](crate::sim::SimBackend), [`MockRobot`](crate::mock::MockRobot) |
//! | [`ArmDrive`] | absolute arm joint targets | same |
//! | [`GripperDrive`] | open / close / hold | same |
//! | [`JointSensor`] | the latest joint state | same |
//! | [`OdometrySensor`] | the latest odometry | same |
//! | [`DepthCamera`] | the latest 87×58 depth frame | `SimBackend`, `MockRobot` |
//! | [`EStop`] | emergency-stop state and request | `HsrCan`, `SimBackend`, `MockRobot` |
//! | [`Poll`] | service the link (receive, decode, heartbeat; advance a simulator) | same |
//! | [`Clock`] | monotonic time | [`ManualClock`](crate::schedule::ManualClock), `MonotonicClock` (std) |
//!
//! Time is an input: every command carries the `now` it is sent at, and sensors return
//! [`Stamped`] samples; no trait reads a clock behind the caller's back. Each trait has a
//! blanket implementation for `&mut T`, so generic code can borrow a backend.
//!
//! The generic user of all of them is [`Cycle`](crate::cycle::Cycle), which every command
//! passes through on its way to a backend (with the [`Safety`](crate::safety::Safety) layer).

use crate::error::ErrorType;
use crate::types::{ArmPose, JointState, Odometry, Stamped, Twist};
use crate::units::Instant;
use ramm_core::action::Gripper;

/// The mobile base.
pub trait BaseDrive: ErrorType {
    /// Commands the body twist `twist`, at time `now`.
    ///
    /// # Errors
    /// The backend's error (bus-off, e-stop, …).
    fn set_twist(&mut self, now: Instant, twist: &Twist) -> Result<(), Self::Error>;
}

/// The arm's five joints.
pub trait ArmDrive: ErrorType {
    /// Commands absolute joint position targets.
    ///
    /// # Errors
    /// The backend's error.
    fn set_arm_targets(&mut self, now: Instant, targets: &ArmPose) -> Result<(), Self::Error>;
}

/// The hand.
pub trait GripperDrive: ErrorType {
    /// Commands the gripper.
    ///
    /// # Errors
    /// The backend's error.
    fn set_gripper(&mut self, now: Instant, command: Gripper) -> Result<(), Self::Error>;
}

/// Joint encoders.
pub trait JointSensor: ErrorType {
    /// The latest complete joint state, or `None` if none has arrived yet.
    ///
    /// # Errors
    /// The backend's error.
    fn joint_state(&mut self) -> Result<Option<Stamped<JointState>>, Self::Error>;
}

/// Base odometry.
pub trait OdometrySensor: ErrorType {
    /// The latest complete odometry sample, or `None` if none has arrived yet.
    ///
    /// # Errors
    /// The backend's error.
    fn odometry(&mut self) -> Result<Option<Stamped<Odometry>>, Self::Error>;
}

/// The head depth camera (87×58 z-depth in metres, row-major).
pub trait DepthCamera: ErrorType {
    /// Copies the latest frame into `out` and returns when it was captured, or `None` (and
    /// leaves `out` alone) if no frame has arrived yet.
    ///
    /// # Errors
    /// [`ErrorKind::Unsupported`](crate::error::ErrorKind::Unsupported)-kind errors when `out`
    /// does not hold [`DEPTH_LEN`](ramm_core::obs::DEPTH_LEN) pixels; the backend's error.
    fn depth_frame(&mut self, out: &mut [f32]) -> Result<Option<Instant>, Self::Error>;
}

/// The emergency stop.
pub trait EStop: ErrorType {
    /// Whether the robot reports its emergency stop as engaged (hardware button, a latched
    /// request, a robot-side fault stop).
    ///
    /// # Errors
    /// The backend's error.
    fn engaged(&mut self) -> Result<bool, Self::Error>;

    /// Asks the robot to engage its emergency stop (latched on the robot side).
    ///
    /// # Errors
    /// The backend's error.
    fn engage(&mut self, now: Instant) -> Result<(), Self::Error>;
}

/// A backend that needs servicing once per tick: receive and decode what arrived, send due
/// heartbeats, advance a simulator to `now`.
pub trait Poll: ErrorType {
    /// Services the backend up to `now`.
    ///
    /// # Errors
    /// The most severe problem met while servicing (bus-off, a robot fault frame, …); lesser
    /// ones are counted by the backend.
    fn poll(&mut self, now: Instant) -> Result<(), Self::Error>;
}

/// A monotonic clock.
pub trait Clock {
    /// Now.
    fn now(&mut self) -> Instant;
}

impl<T: BaseDrive + ?Sized> BaseDrive for &mut T {
    fn set_twist(&mut self, now: Instant, twist: &Twist) -> Result<(), Self::Error> {
        T::set_twist(self, now, twist)
    }
}

impl<T: ArmDrive + ?Sized> ArmDrive for &mut T {
    fn set_arm_targets(&mut self, now: Instant, targets: &ArmPose) -> Result<(), Self::Error> {
        T::set_arm_targets(self, now, targets)
    }
}

impl<T: GripperDrive + ?Sized> GripperDrive for &mut T {
    fn set_gripper(&mut self, now: Instant, command: Gripper) -> Result<(), Self::Error> {
        T::set_gripper(self, now, command)
    }
}

impl<T: JointSensor + ?Sized> JointSensor for &mut T {
    fn joint_state(&mut self) -> Result<Option<Stamped<JointState>>, Self::Error> {
        T::joint_state(self)
    }
}

impl<T: OdometrySensor + ?Sized> OdometrySensor for &mut T {
    fn odometry(&mut self) -> Result<Option<Stamped<Odometry>>, Self::Error> {
        T::odometry(self)
    }
}

impl<T: DepthCamera + ?Sized> DepthCamera for &mut T {
    fn depth_frame(&mut self, out: &mut [f32]) -> Result<Option<Instant>, Self::Error> {
        T::depth_frame(self, out)
    }
}

impl<T: EStop + ?Sized> EStop for &mut T {
    fn engaged(&mut self) -> Result<bool, Self::Error> {
        T::engaged(self)
    }
    fn engage(&mut self, now: Instant) -> Result<(), Self::Error> {
        T::engage(self, now)
    }
}

impl<T: Poll + ?Sized> Poll for &mut T {
    fn poll(&mut self, now: Instant) -> Result<(), Self::Error> {
        T::poll(self, now)
    }
}

impl<T: Clock + ?Sized> Clock for &mut T {
    fn now(&mut self) -> Instant {
        T::now(self)
    }
}
