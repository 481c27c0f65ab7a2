//! Forward kinematics of the HSR arm to the end effector, no_std.
//!
//! The core's [`RobotState`](ramm_core::obs::RobotState) carries the end-effector pose in the
//! base frame; on the robot nothing measures it, so the HAL computes it from the joint angles.
//! The chain and the numbers are the URDF's (`hsr_facts.yaml`, `joints`), the same chain the
//! simulator's kinematics walk (its tests compare the two):
//!
//! ```text
//! base_link ─ arm_lift (z, origin z 0.340) ─ arm_flex (−y, origin (0.141, 0.078, 0))
//!           ─ arm_roll (z, origin (0.005, 0, 0.345)) ─ wrist_flex (−y) ─ wrist_roll (z)
//!           ─ hand_palm (fixed, (0.012, 0, 0.1405), yaw π) ─ ee_tcp (fixed, z 0.065)
//! ```

use ramm_core::obs::ARM_JOINTS;

/// A unit quaternion `[w, x, y, z]`.
type Quat = [f32; 4];
type Vec3 = [f32; 3];

const IDENTITY: Quat = [1.0, 0.0, 0.0, 0.0];

fn qmul(a: Quat, b: Quat) -> Quat {
    let [aw, ax, ay, az] = a;
    let [bw, bx, by, bz] = b;
    [
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ]
}

fn rotate(q: Quat, v: Vec3) -> Vec3 {
    // v' = v + 2w(u×v) + 2u×(u×v), u = (x, y, z).
    let [w, x, y, z] = q;
    let u = [x, y, z];
    let cross = |a: Vec3, b: Vec3| -> Vec3 {
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    };
    let t = cross(u, v).map(|c| 2.0 * c);
    let ut = cross(u, t);
    [v[0] + w * t[0] + ut[0], v[1] + w * t[1] + ut[1], v[2] + w * t[2] + ut[2]]
}

fn about_y(angle: f32) -> Quat {
    let (s, c) = libm::sincosf(0.5 * angle);
    [c, 0.0, s, 0.0]
}

fn about_z(angle: f32) -> Quat {
    let (s, c) = libm::sincosf(0.5 * angle);
    [c, 0.0, 0.0, s]
}

#[derive(Clone, Copy)]
struct Pose {
    t: Vec3,
    q: Quat,
}

impl Pose {
    /// `self ∘ (t, q)`.
    fn then(self, t: Vec3, q: Quat) -> Pose {
        let r = rotate(self.q, t);
        Pose { t: [self.t[0] + r[0], self.t[1] + r[1], self.t[2] + r[2]], q: qmul(self.q, q) }
    }
}

/// URDF joint origins (m).
const ARM_LIFT_Z: f32 = 0.340;
const ARM_FLEX_ORIGIN: Vec3 = [0.141, 0.078, 0.0];
const ARM_ROLL_ORIGIN: Vec3 = [0.005, 0.0, 0.345];
const HAND_PALM_ORIGIN: Vec3 = [0.012, 0.0, 0.1405];
/// `hand_palm_joint` rpy (0, 0, π).
const HAND_PALM_ROTATION: Quat = [0.0, 0.0, 0.0, 1.0];
const EE_TCP_Z: f32 = 0.065;

/// The end-effector (`ee_tcp`) pose in base_link for the arm joints `q` (lift, flex, roll, wrist
/// flex, wrist roll), as `[x, y, z, qw, qx, qy, qz]` with `qw ≥ 0`.
pub fn ee_pose(q: &[f32; ARM_JOINTS]) -> [f32; 7] {
    let [lift, flex, roll, wrist_flex, wrist_roll] = *q;
    let base = Pose { t: [0.0; 3], q: IDENTITY };
    // Axis (0, −1, 0): a rotation by θ about −y is one by −θ about +y.
    let p = base
        .then([0.0, 0.0, ARM_LIFT_Z + lift], IDENTITY)
        .then(ARM_FLEX_ORIGIN, about_y(-flex))
        .then(ARM_ROLL_ORIGIN, about_z(roll))
        .then([0.0; 3], about_y(-wrist_flex))
        .then([0.0; 3], about_z(wrist_roll))
        .then(HAND_PALM_ORIGIN, HAND_PALM_ROTATION)
        .then([0.0, 0.0, EE_TCP_Z], IDENTITY);
    let n = libm::sqrtf(p.q.iter().map(|c| c * c).sum::<f32>()).max(f32::MIN_POSITIVE);
    let sign = if p.q[0] < 0.0 { -1.0 } else { 1.0 };
    let [w, x, y, z] = p.q.map(|c| sign * c / n);
    [p.t[0], p.t[1], p.t[2], w, x, y, z]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// hsr_facts.yaml `arm_rest_pose_check`: all joints 0 → hand_palm_link at
    /// (0.158, 0.078, 0.8255); the TCP is 0.065 further along the palm's z (= base z here).
    #[test]
    fn rest_pose_matches_the_facts() {
        let p = ee_pose(&[0.0; 5]);
        let want = [0.158, 0.078, 0.8255 + 0.065];
        for (a, b) in p.iter().zip(want) {
            assert!((a - b).abs() < 1e-4, "{p:?}");
        }
        // Palm yawed by π: qz = ±1.
        assert!((p[6].abs() - 1.0).abs() < 1e-6 && p[3] >= 0.0);
    }

    /// Flex −π/2 points the arm forward: the TCP moves ahead of the shoulder by the upper arm
    /// (0.345 + 0.005) plus the palm and TCP offsets.
    #[test]
    fn flexed_arm_reaches_forward() {
        let p = ee_pose(&[0.2, -core::f32::consts::FRAC_PI_2, 0.0, 0.0, 0.0]);
        assert!((p[0] - (0.141 + 0.345 + 0.1405 + 0.065)).abs() < 1e-4, "{p:?}");
        assert!((p[2] - (0.340 + 0.2 - 0.005 - 0.012)).abs() < 1e-4, "{p:?}");
    }
}
