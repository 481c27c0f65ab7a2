//! The arm: five position servos with a first-order lag toward their targets.
//!
//! Per joint, each substep: `q̇ = clamp((q* − q)/τ, ±v_max)`, `q ← clamp(q + q̇·dt, lo, hi)`
//! (docs/reference/simulation.md §4), with `τ` = [`hsr::ARM_TAU`] and `v_max`, `lo`, `hi` from
//! [`ramm_core::action::HSR`]. The proportional step is capped at the remaining error, so the
//! servo never overshoots whatever `dt` is. The torso follows the lift through its mimic, and the
//! observed joint velocity is the realised `Δq/dt` of the last substep.

use ramm_core::action::{ActionLimits, HSR};
use ramm_core::obs::ARM_JOINTS;

use super::hsr;

/// One first-order, rate-limited servo substep from `q` toward `target`; returns the new
/// position. A non-finite target holds the joint.
#[inline]
pub(crate) fn servo_step(
    q: f32,
    target: f32,
    tau: f32,
    v_max: f32,
    lo: f32,
    hi: f32,
    dt: f32,
) -> f32 {
    let target = if target.is_finite() { target.max(lo).min(hi) } else { q };
    let alpha = if tau > dt { dt / tau } else { 1.0 };
    let step = v_max * dt;
    let dq = ((target - q) * alpha).max(-step).min(step);
    (q + dq).max(lo).min(hi)
}

/// The arm servos' state and parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmServo {
    q: [f32; ARM_JOINTS],
    qd: [f32; ARM_JOINTS],
    tau: [f32; ARM_JOINTS],
    limits: ActionLimits,
}

impl Default for ArmServo {
    fn default() -> Self {
        Self::new()
    }
}

impl ArmServo {
    /// All joints at 0, at rest, with the HSR's limits and [`hsr::ARM_TAU`].
    pub const fn new() -> Self {
        Self::with_params(HSR, hsr::ARM_TAU)
    }

    /// All joints at 0, at rest, with the joint limits of `limits` and time constants `tau` (s).
    pub const fn with_params(limits: ActionLimits, tau: [f32; ARM_JOINTS]) -> Self {
        Self { q: [0.0; ARM_JOINTS], qd: [0.0; ARM_JOINTS], tau, limits }
    }

    /// Puts the joints at `q` (clamped to the limits), at rest.
    pub fn reset(&mut self, q: &[f32; ARM_JOINTS]) {
        let l = &self.limits;
        for (j, p) in self.q.iter_mut().enumerate() {
            let (lo, hi) = (l.joint_lower[j], l.joint_upper[j]);
            let v = q[j];
            *p = if v.is_finite() { v.max(lo).min(hi) } else { lo.max(0.0).min(hi) };
        }
        self.qd = [0.0; ARM_JOINTS];
    }

    /// One substep of `dt` seconds toward the absolute position `targets` (lift, flex, roll,
    /// wrist flex, wrist roll), e.g. [`ramm_core::action::Setpoint::arm_targets`].
    pub fn step(&mut self, targets: &[f32; ARM_JOINTS], dt: f32) {
        let l = &self.limits;
        for (j, (&target, &tau)) in targets.iter().zip(&self.tau).enumerate() {
            let q = self.q[j];
            let next = servo_step(
                q,
                target,
                tau,
                l.joint_velocity[j],
                l.joint_lower[j],
                l.joint_upper[j],
                dt,
            );
            self.q[j] = next;
            self.qd[j] = if dt > 0.0 { (next - q) / dt } else { 0.0 };
        }
    }

    /// Joint positions (m for the lift, rad otherwise).
    pub fn positions(&self) -> &[f32; ARM_JOINTS] {
        &self.q
    }

    /// Joint velocities over the last substep.
    pub fn velocities(&self) -> &[f32; ARM_JOINTS] {
        &self.qd
    }

    /// The mimic torso lift `0.5 · arm_lift` (m).
    pub fn torso_lift(&self) -> f32 {
        hsr::TORSO_MIMIC * self.q[0]
    }

    /// The limits in use.
    pub fn limits(&self) -> &ActionLimits {
        &self.limits
    }
}
