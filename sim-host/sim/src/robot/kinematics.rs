//! Forward kinematics of the HSR from the URDF joint origins in [`super::hsr`].
//!
//! The chain (hsrb4s.urdf):
//!
//! ```text
//! base_link ─ torso_lift (z, mimic 0.5·arm_lift) ─ head_pan (z, fixed 0) ─ head_tilt (−y, fixed −30°) ─ head_rgbd_sensor_link (optical)
//!          └ arm_lift (z) ─ arm_flex (−y) ─ arm_roll (z) ─ wrist_flex (−y) ─ wrist_roll (z) ─ [ft sensor: identity]
//!                                                                         ─ hand_palm_link ─ ee_tcp (+0.065 z)
//!                                                                                          ├ hand_l_proximal (x) ─ distal ─ finger tip
//!                                                                                          └ hand_r_proximal (−x) ─ distal ─ finger tip
//! ```
//!
//! All poses are in base_link, which coincides with base_footprint (the URDF joint between them
//! has no origin), so base_link is on the floor. The passive finger springs are held at 0, so
//! `hand_*_proximal_link` and `hand_*_spring_proximal_link` coincide.

use glam::{Quat, Vec3};
use ramm_core::obs::ARM_JOINTS;

use super::hsr;
use crate::geometry::Pose;

/// The robot frames the simulator uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Link {
    /// `base_link` (= base_footprint, on the floor).
    Base,
    /// `torso_lift_link`.
    TorsoLift,
    /// `head_pan_link`.
    HeadPan,
    /// `head_tilt_link`.
    HeadTilt,
    /// `head_rgbd_sensor_link`: the depth camera's optical frame (z forward, x right, y down).
    CameraOptical,
    /// `arm_lift_link`.
    ArmLift,
    /// `arm_flex_link`.
    ArmFlex,
    /// `arm_roll_link`.
    ArmRoll,
    /// `wrist_flex_link`.
    WristFlex,
    /// `wrist_roll_link` (= `wrist_ft_sensor_mount_link`: the ft-sensor frames compose to the
    /// identity).
    WristRoll,
    /// `hand_palm_link`.
    HandPalm,
    /// The authors' tool centre point, 0.065 m along the palm's z.
    EeTcp,
    /// `hand_l_spring_proximal_link` (spring at 0).
    HandLProximal,
    /// `hand_l_distal_link`.
    HandLDistal,
    /// `hand_l_finger_tip_frame`.
    HandLFingerTip,
    /// `hand_r_spring_proximal_link` (spring at 0).
    HandRProximal,
    /// `hand_r_distal_link`.
    HandRDistal,
    /// `hand_r_finger_tip_frame`.
    HandRFingerTip,
}

impl Link {
    /// Number of links.
    pub const COUNT: usize = 18;

    /// Every link, in index order.
    pub const ALL: [Link; Link::COUNT] = [
        Link::Base,
        Link::TorsoLift,
        Link::HeadPan,
        Link::HeadTilt,
        Link::CameraOptical,
        Link::ArmLift,
        Link::ArmFlex,
        Link::ArmRoll,
        Link::WristFlex,
        Link::WristRoll,
        Link::HandPalm,
        Link::EeTcp,
        Link::HandLProximal,
        Link::HandLDistal,
        Link::HandLFingerTip,
        Link::HandRProximal,
        Link::HandRDistal,
        Link::HandRFingerTip,
    ];

    /// The index into [`LinkPoses`].
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The URDF link name (`ee_tcp` is the authors' frame, not in the URDF).
    pub const fn urdf_name(self) -> &'static str {
        match self {
            Link::Base => "base_link",
            Link::TorsoLift => "torso_lift_link",
            Link::HeadPan => "head_pan_link",
            Link::HeadTilt => "head_tilt_link",
            Link::CameraOptical => "head_rgbd_sensor_link",
            Link::ArmLift => "arm_lift_link",
            Link::ArmFlex => "arm_flex_link",
            Link::ArmRoll => "arm_roll_link",
            Link::WristFlex => "wrist_flex_link",
            Link::WristRoll => "wrist_roll_link",
            Link::HandPalm => "hand_palm_link",
            Link::EeTcp => "ee_tcp",
            Link::HandLProximal => "hand_l_spring_proximal_link",
            Link::HandLDistal => "hand_l_distal_link",
            Link::HandLFingerTip => "hand_l_finger_tip_frame",
            Link::HandRProximal => "hand_r_spring_proximal_link",
            Link::HandRDistal => "hand_r_distal_link",
            Link::HandRFingerTip => "hand_r_finger_tip_frame",
        }
    }
}

const _: () = assert!(Link::HandRFingerTip.index() + 1 == Link::COUNT);

/// A joint configuration: the five arm joints in `ramm_core` order and the hand motor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmJoints {
    /// `arm_lift` (m), `arm_flex`, `arm_roll`, `wrist_flex`, `wrist_roll` (rad).
    pub arm: [f32; ARM_JOINTS],
    /// `hand_motor_joint` (rad): [`hsr::HAND_MOTOR_UPPER`] is fully open, 0 is touching.
    pub hand_motor: f32,
}

impl ArmJoints {
    /// All joints at 0 (arm straight up, fingers touching).
    pub const ZERO: ArmJoints = ArmJoints { arm: [0.0; ARM_JOINTS], hand_motor: 0.0 };

    /// `arm` with the hand at `hand_motor`.
    pub const fn new(arm: [f32; ARM_JOINTS], hand_motor: f32) -> Self {
        Self { arm, hand_motor }
    }

    /// The mimic torso lift, `0.5 · arm_lift`.
    pub const fn torso_lift(&self) -> f32 {
        hsr::TORSO_MIMIC * self.arm[0]
    }
}

/// The pose of every [`Link`] in base_link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkPoses {
    poses: [Pose; Link::COUNT],
}

impl Default for LinkPoses {
    fn default() -> Self {
        Self::new()
    }
}

impl LinkPoses {
    /// All identity (call [`forward`] before use).
    pub const fn new() -> Self {
        Self { poses: [Pose::IDENTITY; Link::COUNT] }
    }

    /// The poses for `q` (a convenience around [`forward`]).
    pub fn at(q: &ArmJoints) -> Self {
        let mut out = Self::new();
        forward(q, &mut out);
        out
    }

    /// The pose of `link` in base_link.
    #[inline]
    pub fn get(&self, link: Link) -> &Pose {
        &self.poses[link.index()]
    }

    /// All poses, indexed by [`Link::index`].
    pub fn as_slice(&self) -> &[Pose; Link::COUNT] {
        &self.poses
    }

    /// The end-effector frame (the authors' TCP) in base_link.
    pub fn ee_tcp(&self) -> &Pose {
        self.get(Link::EeTcp)
    }

    /// `hand_palm_link` in base_link.
    pub fn hand_palm(&self) -> &Pose {
        self.get(Link::HandPalm)
    }

    /// The head depth camera's optical frame (z forward, x right, y down) in base_link.
    pub fn camera_optical(&self) -> &Pose {
        self.get(Link::CameraOptical)
    }

    #[inline]
    fn set(&mut self, link: Link, pose: Pose) -> Pose {
        self.poses[link.index()] = pose;
        pose
    }
}

/// `parent ∘ origin ∘ Rot(axis, angle)`: a revolute joint.
#[inline]
fn revolute(parent: &Pose, origin: &Pose, rotation: Quat) -> Pose {
    parent.mul(&Pose { translation: origin.translation, rotation: origin.rotation * rotation })
}

/// `parent ∘ origin ∘ Trans(z · d)`: a prismatic joint along z.
#[inline]
fn prismatic_z(parent: &Pose, origin: &Pose, d: f32) -> Pose {
    let local = Pose {
        translation: origin.translation + origin.rotation * Vec3::new(0.0, 0.0, d),
        rotation: origin.rotation,
    };
    parent.mul(&local)
}

/// Writes the pose of every link in base_link for the configuration `q`. Allocation-free.
///
/// Head pan and tilt are the authors' fixed values ([`hsr::HEAD_PAN`], [`hsr::HEAD_TILT`]);
/// the torso follows the arm lift through its mimic. Joint values are used as given (the servo
/// keeps them within limits).
pub fn forward(q: &ArmJoints, out: &mut LinkPoses) {
    let [lift, flex, roll, wrist_flex, wrist_roll] = q.arm;
    let base = out.set(Link::Base, Pose::IDENTITY);

    let torso =
        out.set(Link::TorsoLift, prismatic_z(&base, &hsr::TORSO_LIFT_ORIGIN, q.torso_lift()));
    let pan = out.set(
        Link::HeadPan,
        revolute(&torso, &hsr::HEAD_PAN_ORIGIN, Quat::from_rotation_z(hsr::HEAD_PAN)),
    );
    // Axis (0, −1, 0): a rotation by θ about −y is one by −θ about +y.
    let tilt = out.set(
        Link::HeadTilt,
        revolute(&pan, &hsr::HEAD_TILT_ORIGIN, Quat::from_rotation_y(-hsr::HEAD_TILT)),
    );
    out.set(Link::CameraOptical, tilt.mul(&hsr::HEAD_RGBD_ORIGIN));

    let lift_link = out.set(Link::ArmLift, prismatic_z(&base, &hsr::ARM_LIFT_ORIGIN, lift));
    let flex_link = out.set(
        Link::ArmFlex,
        revolute(&lift_link, &hsr::ARM_FLEX_ORIGIN, Quat::from_rotation_y(-flex)),
    );
    let roll_link = out.set(
        Link::ArmRoll,
        revolute(&flex_link, &hsr::ARM_ROLL_ORIGIN, Quat::from_rotation_z(roll)),
    );
    let wflex_link = out.set(
        Link::WristFlex,
        revolute(&roll_link, &hsr::WRIST_FLEX_ORIGIN, Quat::from_rotation_y(-wrist_flex)),
    );
    // wrist_roll_joint's child is wrist_ft_sensor_mount_link; the two fixed ft-sensor joints
    // after it compose to the identity, so this is wrist_roll_link.
    let wroll_link = out.set(
        Link::WristRoll,
        revolute(&wflex_link, &hsr::WRIST_ROLL_ORIGIN, Quat::from_rotation_z(wrist_roll)),
    );
    let palm = out.set(Link::HandPalm, wroll_link.mul(&hsr::HAND_PALM_ORIGIN));
    out.set(Link::EeTcp, palm.mul(&hsr::EE_TCP_ORIGIN));

    // Fingers: proximal about ±x by hand_motor (spring 0), distal about ±x by
    // −hand_motor + offset, so the distal link sits at a constant `offset` to the palm.
    let h = q.hand_motor;
    let distal = -h + hsr::HAND_DISTAL_OFFSET;
    let l_prox = out.set(
        Link::HandLProximal,
        revolute(&palm, &hsr::HAND_L_PROXIMAL_ORIGIN, Quat::from_rotation_x(h)),
    );
    let l_dist = out.set(
        Link::HandLDistal,
        revolute(&l_prox, &hsr::HAND_DISTAL_ORIGIN, Quat::from_rotation_x(distal)),
    );
    out.set(Link::HandLFingerTip, l_dist.mul(&hsr::HAND_L_FINGER_TIP_ORIGIN));
    let r_prox = out.set(
        Link::HandRProximal,
        revolute(&palm, &hsr::HAND_R_PROXIMAL_ORIGIN, Quat::from_rotation_x(-h)),
    );
    let r_dist = out.set(
        Link::HandRDistal,
        revolute(&r_prox, &hsr::HAND_DISTAL_ORIGIN, Quat::from_rotation_x(-distal)),
    );
    out.set(Link::HandRFingerTip, r_dist.mul(&hsr::HAND_R_FINGER_TIP_ORIGIN));
}

/// The gripper opening (m) between the pads at hand motor angle `hand_motor` (passive springs
/// at 0): `0.07·(sin q_L + sin q_R) + 2·0.002194` with `q_L = q_R = hand_motor`, floored at 0
/// (below about −0.031 rad the pads would pass through each other; the real fingers stall).
/// src: `gripper.opening_width_formula`.
pub fn opening_width(hand_motor: f32) -> f32 {
    (2.0 * hsr::FINGER_LENGTH * hand_motor.sin() + 2.0 * hsr::PAD_OFFSET).max(0.0)
}

/// The hand motor angle that gives the opening `width` (m), the inverse of [`opening_width`],
/// clamped to `[0, HAND_MOTOR_UPPER]`'s width range first.
pub fn hand_motor_for_width(width: f32) -> f32 {
    let s = (width - 2.0 * hsr::PAD_OFFSET) / (2.0 * hsr::FINGER_LENGTH);
    let s_max = hsr::HAND_MOTOR_UPPER.sin();
    let s = if s.is_nan() { 0.0 } else { s };
    s.max(-2.0 * hsr::PAD_OFFSET / (2.0 * hsr::FINGER_LENGTH)).min(s_max).asin()
}

/// A pose as the observation layout writes it: `[x, y, z, qw, qx, qy, qz]`, with the quaternion
/// sign chosen so that `qw ≥ 0` (q and −q are the same rotation; one sign keeps the observation
/// continuous).
pub fn pose_to_array(p: &Pose) -> [f32; 7] {
    let q = if p.rotation.w < 0.0 { -p.rotation } else { p.rotation };
    let t = p.translation;
    [t.x, t.y, t.z, q.w, q.x, q.y, q.z]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// f32 FK against the f32 hand values in `hsr_facts.yaml` (printed to 4 decimals).
    const FACTS_TOL: f32 = 1e-4;

    #[test]
    fn ft_sensor_frames_compose_to_identity() {
        let t = hsr::WRIST_FT_MOUNT_TO_FRAME.mul(&hsr::WRIST_FT_FRAME_TO_ROLL);
        assert!(t.translation.length() < 1e-7, "{t:?}");
        assert!(t.rotation.angle_between(Quat::IDENTITY) < 1e-6, "{t:?}");
    }

    #[test]
    fn width_formula_matches_the_facts_table() {
        // src: gripper.width_at_hand_motor.
        for (q, w) in [(1.24, 0.1368), (1.0, 0.1222), (0.5, 0.0715), (0.0, 0.0044)] {
            assert!((opening_width(q) - w).abs() < FACTS_TOL, "q {q}: {}", opening_width(q));
            assert!((hand_motor_for_width(w) - q).abs() < 2e-3, "w {w}");
        }
        assert_eq!(opening_width(hsr::HAND_MOTOR_LOWER), 0.0);
    }
}
