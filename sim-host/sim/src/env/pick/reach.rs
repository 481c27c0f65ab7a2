//! The HSR's side-grasp posture: the arm family the pick task starts in and the scripted
//! controller grasps with.
//!
//! Arm angle φ: `arm_flex = −φ`, `wrist_flex = φ − π/2`, rolls 0. The arm's pitch and the
//! wrist's cancel, so the palm stays horizontal with its z (the approach axis) along the base's
//! +x and the fingers opening along the base's ±y, whatever φ. At φ = π/2 the arm is
//! horizontal and the TCP sits 0.69 m ahead of the base centre at `z = 0.32 + lift`; raising
//! the arm (φ < π/2) gains height beyond the lift's 0.69 m travel at a small loss of reach.
//!
//! Why a side grasp: a top-down grasp reaches only 0.47 m from the base centre, 0.25 m past
//! the base's edge, so cubes deeper on the table than that are out of reach without a base–table
//! collision; the side grasp reaches 0.69 m. The TCP is held [`GRASP_HEIGHT`] above the cube
//! centre so that the arm links (not simulated against the table) clear the table top.

use core::f32::consts::FRAC_PI_2;

use ramm_core::action::HSR;
use ramm_core::obs::ARM_JOINTS;

use crate::geometry::Vec3;
use crate::robot::{ArmJoints, LinkPoses};

/// Height of the TCP above the cube centre in a side grasp (m).
pub const GRASP_HEIGHT: f32 = 0.015;
/// Range of the arm angle φ the posture uses (rad): flex and wrist flex stay within their
/// limits.
const PHI: [f32; 2] = [0.35, 2.6];

/// The side-grasp arm (lift, flex, roll, wrist flex, wrist roll) for a lift and arm angle φ.
pub fn posture(lift: f32, phi: f32) -> [f32; ARM_JOINTS] {
    [lift, -phi, 0.0, phi - FRAC_PI_2, 0.0]
}

/// The TCP (`ee_tcp`) position in base_link for the arm joints `arm`.
pub fn tcp_in_base(arm: &[f32; ARM_JOINTS]) -> Vec3 {
    LinkPoses::at(&ArmJoints::new(*arm, 0.0)).ee_tcp().translation
}

/// The side-grasp arm whose TCP is at height `z` (m, base frame): φ = π/2 with the lift for `z`
/// when that is within the lift's travel; otherwise the lift at its limit and φ found by
/// bisection (the TCP height falls monotonically with φ over the posture's range). Heights out
/// of reach give the nearest reachable posture.
pub fn side_grasp_arm(z: f32) -> [f32; ARM_JOINTS] {
    let (lo, hi) = (HSR.joint_lower[0], HSR.joint_upper[0]);
    let z0 = tcp_in_base(&posture(0.0, FRAC_PI_2)).z;
    let lift = z - z0;
    if (lo..=hi).contains(&lift) {
        return posture(lift, FRAC_PI_2);
    }
    let lift = if lift > hi { hi } else { lo };
    // z(φ) decreases with φ: bisect for z(φ) = z.
    let (mut a, mut b) = (PHI[0], PHI[1]);
    for _ in 0..30 {
        let m = 0.5 * (a + b);
        if tcp_in_base(&posture(lift, m)).z > z {
            a = m;
        } else {
            b = m;
        }
    }
    posture(lift, 0.5 * (a + b))
}
