//! The gripper: the single actuated `hand_motor_joint` as a scalar with a servo lag and a rate.
//!
//! [`Gripper::Open`] drives toward [`hsr::HAND_MOTOR_UPPER`] (1.24 rad, 0.137 m), and
//! [`Gripper::Close`] toward [`hsr::HAND_MOTOR_LOWER`] (−0.798 rad), the authors' binary targets
//! (`hsr_facts.yaml: gripper.authors_isaaclab_control`); [`Gripper::Hold`] keeps the last target.
//! The motion is [`super::arm`]'s servo law with [`hsr::HAND_TAU`] and the URDF velocity limit
//! [`hsr::HAND_MOTOR_VELOCITY`]. The opening follows from [`opening_width`]. Contact with an
//! object is the pick environment's business: it can stop the fingers with
//! [`Hand::stall_at`].

use ramm_core::action::Gripper;

use super::arm::servo_step;
use super::hsr;
use super::kinematics::opening_width;

/// The hand motor's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hand {
    q: f32,
    qd: f32,
    target: f32,
}

impl Default for Hand {
    fn default() -> Self {
        Self::new()
    }
}

impl Hand {
    /// Fully open, at rest, with the open target.
    pub const fn new() -> Self {
        Self { q: hsr::HAND_MOTOR_UPPER, qd: 0.0, target: hsr::HAND_MOTOR_UPPER }
    }

    /// At `q` (clamped to the joint range), at rest, holding `q`.
    pub fn reset(&mut self, q: f32) {
        let q = if q.is_finite() { q } else { hsr::HAND_MOTOR_UPPER };
        self.q = q.max(hsr::HAND_MOTOR_LOWER).min(hsr::HAND_MOTOR_UPPER);
        self.qd = 0.0;
        self.target = self.q;
    }

    /// One substep of `dt` seconds under the command `cmd`.
    pub fn step(&mut self, cmd: Gripper, dt: f32) {
        self.target = match cmd {
            Gripper::Hold => self.target,
            Gripper::Open => hsr::HAND_MOTOR_UPPER,
            Gripper::Close => hsr::HAND_MOTOR_LOWER,
        };
        let q = self.q;
        self.q = servo_step(
            q,
            self.target,
            hsr::HAND_TAU,
            hsr::HAND_MOTOR_VELOCITY,
            hsr::HAND_MOTOR_LOWER,
            hsr::HAND_MOTOR_UPPER,
            dt,
        );
        self.qd = if dt > 0.0 { (self.q - q) / dt } else { 0.0 };
    }

    /// Stops a closing hand at `q_contact` (rad): if the motor is below it, it is put back there
    /// and its velocity zeroed. For the pick environment, when the pads touch the object.
    pub fn stall_at(&mut self, q_contact: f32) {
        if q_contact.is_finite() && self.q < q_contact {
            self.q = q_contact.min(hsr::HAND_MOTOR_UPPER);
            self.qd = 0.0;
        }
    }

    /// The hand motor angle (rad).
    pub fn angle(&self) -> f32 {
        self.q
    }

    /// The hand motor velocity over the last substep (rad/s).
    pub fn velocity(&self) -> f32 {
        self.qd
    }

    /// The target the motor is driving toward (rad).
    pub fn target(&self) -> f32 {
        self.target
    }

    /// The opening between the pads (m).
    pub fn width(&self) -> f32 {
        opening_width(self.q)
    }
}
