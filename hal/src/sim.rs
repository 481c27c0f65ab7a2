//! The sim backend: the device traits over any simulated world, in simulated time.
//!
//! `ramm-host` implements [`SimWorld`] for the simulator's navigation and pick tasks
//! (`ramm_host::hal_sim`); the loop-in-sim tests, the evaluation and the main job drive those
//! worlds through [`SimBackend`], the
//! [`Cycle`](crate::cycle::Cycle) and the [`Safety`](crate::safety::Safety) layer exactly as
//! they drive the robot over CAN. The simulator cannot fail: the error type is
//! [`Infallible`].
//!
//! Time: [`Poll::poll`]`(now)` advances the world by whole control periods
//! ([`SimWorld::period`]) under the last commands until the world's time reaches `now`; the
//! samples are stamped with the world's time. The first poll fixes the world's time origin.

use crate::device::{
    ArmDrive, BaseDrive, DepthCamera, EStop, GripperDrive, JointSensor, OdometrySensor, Poll,
};
use crate::error::ErrorType;
use crate::types::{ArmPose, JointState, Odometry, Stamped, Twist};
use crate::units::{Duration, Instant, PERIOD};
use core::convert::Infallible;
use ramm_core::action::{Gripper, Setpoint};

/// A simulated robot in its world.
pub trait SimWorld {
    /// Advances the world by one [`SimWorld::period`] under `setpoint`.
    fn advance(&mut self, setpoint: &Setpoint);
    /// The measured joint state now.
    fn joint_state(&mut self) -> JointState;
    /// The measured odometry now.
    fn odometry(&mut self) -> Odometry;
    /// The depth frame held now, and whether it was captured at the current step (depth runs
    /// slower than control); `None` when the world has no camera.
    fn depth(&mut self) -> Option<(&[f32], bool)>;
    /// The world's step.
    fn period(&self) -> Duration {
        PERIOD
    }
}

impl<W: SimWorld + ?Sized> SimWorld for &mut W {
    fn advance(&mut self, setpoint: &Setpoint) {
        W::advance(self, setpoint)
    }
    fn joint_state(&mut self) -> JointState {
        W::joint_state(self)
    }
    fn odometry(&mut self) -> Odometry {
        W::odometry(self)
    }
    fn depth(&mut self) -> Option<(&[f32], bool)> {
        W::depth(self)
    }
    fn period(&self) -> Duration {
        W::period(self)
    }
}

/// Most world steps one [`Poll::poll`] runs (a poll far in the future catches up this much).
pub const MAX_STEPS_PER_POLL: u32 = 300;

/// The device traits over a [`SimWorld`].
#[derive(Debug)]
pub struct SimBackend<W> {
    world: W,
    t: Option<Instant>,
    twist: Twist,
    arm: Option<ArmPose>,
    gripper: Gripper,
    estop: bool,
    steps: u64,
    joints: Option<Stamped<JointState>>,
    odom: Option<Stamped<Odometry>>,
    depth_stamp: Option<Instant>,
}

impl<W: SimWorld> SimBackend<W> {
    /// The backend over `world`; the arm holds where it is until commanded.
    pub fn new(world: W) -> Self {
        Self {
            world,
            t: None,
            twist: Twist::ZERO,
            arm: None,
            gripper: Gripper::Hold,
            estop: false,
            steps: 0,
            joints: None,
            odom: None,
            depth_stamp: None,
        }
    }
    /// The world.
    pub fn world(&self) -> &W {
        &self.world
    }
    /// The world, mutably (episode resets between runs).
    pub fn world_mut(&mut self) -> &mut W {
        &mut self.world
    }
    /// World steps run.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// The world's time (`None` before the first poll).
    pub fn time(&self) -> Option<Instant> {
        self.t
    }
    /// Releases the simulated e-stop.
    pub fn release_estop(&mut self) {
        self.estop = false;
    }
    /// Forgets the commands (after a world reset): zero twist, arm held, gripper held.
    pub fn clear_commands(&mut self) {
        self.twist = Twist::ZERO;
        self.arm = None;
        self.gripper = Gripper::Hold;
    }

    fn sample(&mut self, t: Instant) {
        let j = self.world.joint_state();
        let o = self.world.odometry();
        self.joints = Some(Stamped::new(t, j));
        self.odom = Some(Stamped::new(t, o));
        if let Some((_, fresh)) = self.world.depth()
            && (fresh || self.depth_stamp.is_none())
        {
            self.depth_stamp = Some(t);
        }
    }

    fn setpoint(&self) -> Setpoint {
        let held = self.joints.map(|j| j.value.position).unwrap_or_default();
        let arm = self.arm.unwrap_or(held).to_array();
        if self.estop {
            // The robot's own e-stop: brakes the base and holds the arm, whatever is commanded.
            let q = held.to_array();
            return Setpoint { base_twist: [0.0; 3], arm_targets: q, gripper: Gripper::Hold };
        }
        Setpoint { base_twist: self.twist.to_array(), arm_targets: arm, gripper: self.gripper }
    }
}

impl<W> ErrorType for SimBackend<W> {
    type Error = Infallible;
}

impl<W: SimWorld> Poll for SimBackend<W> {
    fn poll(&mut self, now: Instant) -> Result<(), Infallible> {
        let Some(mut t) = self.t else {
            self.t = Some(now);
            self.sample(now);
            return Ok(());
        };
        let period = self.world.period();
        let mut budget = MAX_STEPS_PER_POLL;
        while t + period <= now && budget > 0 {
            let sp = self.setpoint();
            self.world.advance(&sp);
            t += period;
            self.steps += 1;
            budget -= 1;
            self.sample(t);
        }
        self.t = Some(t);
        Ok(())
    }
}

impl<W: SimWorld> BaseDrive for SimBackend<W> {
    fn set_twist(&mut self, _now: Instant, twist: &Twist) -> Result<(), Infallible> {
        self.twist = *twist;
        Ok(())
    }
}

impl<W: SimWorld> ArmDrive for SimBackend<W> {
    fn set_arm_targets(&mut self, _now: Instant, targets: &ArmPose) -> Result<(), Infallible> {
        self.arm = Some(*targets);
        Ok(())
    }
}

impl<W: SimWorld> GripperDrive for SimBackend<W> {
    fn set_gripper(&mut self, _now: Instant, command: Gripper) -> Result<(), Infallible> {
        self.gripper = command;
        Ok(())
    }
}

impl<W: SimWorld> JointSensor for SimBackend<W> {
    fn joint_state(&mut self) -> Result<Option<Stamped<JointState>>, Infallible> {
        Ok(self.joints)
    }
}

impl<W: SimWorld> OdometrySensor for SimBackend<W> {
    fn odometry(&mut self) -> Result<Option<Stamped<Odometry>>, Infallible> {
        Ok(self.odom)
    }
}

impl<W: SimWorld> DepthCamera for SimBackend<W> {
    /// Copies the held frame; `Ok(None)` when there is none or `out` has another length.
    fn depth_frame(&mut self, out: &mut [f32]) -> Result<Option<Instant>, Infallible> {
        let stamp = self.depth_stamp;
        match self.world.depth() {
            Some((d, _)) if d.len() == out.len() => {
                out.copy_from_slice(d);
                Ok(stamp)
            }
            _ => Ok(None),
        }
    }
}

impl<W: SimWorld> EStop for SimBackend<W> {
    fn engaged(&mut self) -> Result<bool, Infallible> {
        Ok(self.estop)
    }
    fn engage(&mut self, _now: Instant) -> Result<(), Infallible> {
        self.estop = true;
        Ok(())
    }
}
