//! Every Toyota HSR (hsrb4s) number the robot model uses, in one place.
//!
//! Each constant names its source as `src: <hsr_facts.yaml key>`;
//! `sim-host/assets/hsr/hsr_facts.yaml` in turn names the upstream file and commit (the URDF is
//! hsr-project/hsrb_description `robots/hsrb4s.urdf` @ 90d003ff, copied to
//! `sim-host/assets/hsr/hsrb4s.urdf`; collision fits come from the authors' IsaacLab USD,
//! `sim-host/assets/hsr/isaaclab_hsr_usd_collision.json`).
//!
//! Joint limits, joint velocity limits, base command scales and base acceleration limits are
//! **not** repeated here: they live in [`ramm_core::action::HSR`], which the policy's action
//! post-processing uses, so the simulator and the controller agree by construction.
//!
//! Joint origins are written as [`Pose`]s (parent → child, the URDF `<origin xyz rpy>`); the
//! URDF's `rpy` is `Rz(yaw)·Ry(pitch)·Rx(roll)`, and the quaternions below are that product
//! worked out by hand (the comparison test against the parsed URDF checks every one of them).

use core::f32::consts::{FRAC_1_SQRT_2, FRAC_PI_6};

use glam::{Quat, Vec3};

use super::kinematics::Link;
use crate::geometry::Pose;

/// `const` pose from a translation and a rotation.
const fn pose(x: f32, y: f32, z: f32, rotation: Quat) -> Pose {
    Pose { translation: Vec3::new(x, y, z), rotation }
}

/// `const` pure translation.
const fn at(x: f32, y: f32, z: f32) -> Pose {
    pose(x, y, z, Quat::IDENTITY)
}

// ------------------------------------------------------------------------------------ arm chain

/// `arm_lift_joint` origin in base_link (prismatic along +z). src: `joints.arm_lift_joint`.
pub const ARM_LIFT_ORIGIN: Pose = at(0.0, 0.0, 0.340);
/// `torso_lift_joint` origin in base_link (prismatic along +z). src: `joints.torso_lift_joint`.
pub const TORSO_LIFT_ORIGIN: Pose = at(0.0, 0.0, 0.752);
/// Torso mimic: `torso_lift = TORSO_MIMIC · arm_lift`. src: `joints.torso_lift_joint.mimic`.
pub const TORSO_MIMIC: f32 = 0.5;
/// `arm_flex_joint` origin in arm_lift_link (axis −y). src: `joints.arm_flex_joint`.
pub const ARM_FLEX_ORIGIN: Pose = at(0.141, 0.078, 0.0);
/// `arm_roll_joint` origin in arm_flex_link (axis +z). src: `joints.arm_roll_joint`.
pub const ARM_ROLL_ORIGIN: Pose = at(0.005, 0.0, 0.345);
/// `wrist_flex_joint` origin in arm_roll_link (axis −y; identity). src: `joints.wrist_flex_joint`.
pub const WRIST_FLEX_ORIGIN: Pose = Pose::IDENTITY;
/// `wrist_roll_joint` origin in wrist_flex_link (axis +z; identity; child
/// `wrist_ft_sensor_mount_link`). src: `joints.wrist_roll_joint`.
pub const WRIST_ROLL_ORIGIN: Pose = Pose::IDENTITY;
/// `wrist_ft_sensor_frame_joint`: mount → ft frame, xyz (0, 0, 0.0735), rpy (π, 0, 0).
/// src: `joints.wrist_ft_chain` (URDF).
pub const WRIST_FT_MOUNT_TO_FRAME: Pose =
    pose(0.0, 0.0, 0.0735, Quat::from_xyzw(1.0, 0.0, 0.0, 0.0));
/// `wrist_ft_sensor_frame_inverse_joint`: ft frame → wrist_roll_link, xyz (0, 0, 0.0735),
/// rpy (−π, 0, 0). Composed with [`WRIST_FT_MOUNT_TO_FRAME`] it is the identity (tested), so the
/// forward kinematics treats wrist_roll_link as the wrist_roll joint frame.
/// src: `joints.wrist_ft_chain` (URDF).
pub const WRIST_FT_FRAME_TO_ROLL: Pose =
    pose(0.0, 0.0, 0.0735, Quat::from_xyzw(-1.0, 0.0, 0.0, 0.0));
/// `hand_palm_joint` (fixed) in wrist_roll_link: xyz (0.012, 0, 0.1405), rpy (0, 0, π).
/// src: `joints.hand_palm_joint`.
pub const HAND_PALM_ORIGIN: Pose = pose(0.012, 0.0, 0.1405, Quat::from_xyzw(0.0, 0.0, 1.0, 0.0));
/// The authors' tool centre point in hand_palm_link: +0.065 m along palm z. src: `joints.ee_tcp`.
pub const EE_TCP_ORIGIN: Pose = at(0.0, 0.0, 0.065);

// ------------------------------------------------------------------------------------ head

/// `head_pan_joint` origin in torso_lift_link (axis +z; identity). src: `joints.head_pan_joint`.
pub const HEAD_PAN_ORIGIN: Pose = Pose::IDENTITY;
/// `head_tilt_joint` origin in head_pan_link (axis −y). src: `joints.head_tilt_joint`.
pub const HEAD_TILT_ORIGIN: Pose = at(0.02, 0.0, 0.0);
/// Head pan, fixed by the authors. src: `head_camera.authors_fixed_head.head_pan`.
pub const HEAD_PAN: f32 = 0.0;
/// Head tilt, fixed by the authors at 30° below horizontal (negative looks down).
/// src: `head_camera.authors_fixed_head.head_tilt_joint_equiv` (−0.5236).
pub const HEAD_TILT: f32 = -FRAC_PI_6;
/// `head_rgbd_sensor_joint` (fixed) in head_tilt_link: xyz (−0.079796, 0.022, 0.215172),
/// rpy (−π/2, 0, −π/2) = quaternion (w ½, x −½, y ½, z −½). The child is an optical frame:
/// z forward (= head_tilt_link +x), x right, y down. src: `head_camera.mount`.
pub const HEAD_RGBD_ORIGIN: Pose =
    pose(-0.079796, 0.022, 0.215172, Quat::from_xyzw(-0.5, 0.5, -0.5, 0.5));

// ------------------------------------------------------------------------------------ hand

/// `hand_motor_joint` lower limit (rad); the authors' "close" target. src:
/// `joints.hand_motor_joint.limit.lower`, `gripper.authors_isaaclab_control.close_target`.
pub const HAND_MOTOR_LOWER: f32 = -0.798;
/// `hand_motor_joint` upper limit (rad) = fully open; the authors' "open" target. src:
/// `joints.hand_motor_joint.limit.upper`, `gripper.authors_isaaclab_control.open_target`.
pub const HAND_MOTOR_UPPER: f32 = 1.24;
/// `hand_motor_joint` velocity limit (rad/s). src: `joints.hand_motor_joint.limit.velocity`.
pub const HAND_MOTOR_VELOCITY: f32 = 1.0;
/// `hand_l_proximal_joint` origin in hand_palm_link (axis +x, mimics hand_motor).
/// src: `joints.hand_l_proximal_joint`.
pub const HAND_L_PROXIMAL_ORIGIN: Pose = at(-0.01675, -0.0245, -0.0175);
/// `hand_r_proximal_joint` origin in hand_palm_link (axis −x, mimics hand_motor).
/// src: `joints.hand_r_proximal_joint`.
pub const HAND_R_PROXIMAL_ORIGIN: Pose = at(-0.01675, 0.0245, -0.0175);
/// `hand_{l,r}_mimic_distal_joint` origin in the spring-proximal link (the passive spring joint
/// before it has an identity origin and is held at 0 here). src:
/// `joints.hand_l_mimic_distal_joint`.
pub const HAND_DISTAL_ORIGIN: Pose = at(0.0, 0.0, 0.07);
/// `hand_{l,r}_distal_joint` mimic: `q = −hand_motor + HAND_DISTAL_OFFSET` (pads stay at a
/// constant −0.087 rad to the palm). src: `joints.hand_l_distal_joint.mimic`.
pub const HAND_DISTAL_OFFSET: f32 = -0.087;
/// `hand_l_finger_tip_frame_joint` in hand_l_distal_link: xyz (0.01675, 0.01865, 0.04289),
/// rpy (−π/2, 0, 0). src: `joints.hand_l_finger_tip_frame_joint`.
pub const HAND_L_FINGER_TIP_ORIGIN: Pose =
    pose(0.01675, 0.01865, 0.04289, Quat::from_xyzw(-FRAC_1_SQRT_2, 0.0, 0.0, FRAC_1_SQRT_2));
/// `hand_r_finger_tip_frame_joint` in hand_r_distal_link: xyz (0.01675, −0.01865, 0.04289),
/// rpy (π/2, 0, 0). src: `joints.hand_r_finger_tip_frame_joint`.
pub const HAND_R_FINGER_TIP_ORIGIN: Pose =
    pose(0.01675, -0.01865, 0.04289, Quat::from_xyzw(FRAC_1_SQRT_2, 0.0, 0.0, FRAC_1_SQRT_2));
/// Proximal finger length in the width formula (m). src: `gripper.opening_width_formula`.
pub const FINGER_LENGTH: f32 = 0.07;
/// Per-side pad offset in the width formula (m): 0.0245 − (0.01865·cos 0.087 + 0.04289·sin 0.087).
/// src: `gripper.opening_width_formula`.
pub const PAD_OFFSET: f32 = 0.002194;

// ------------------------------------------------------------------------------------ camera

/// Head depth camera pose check value: position in base_link at torso 0. src:
/// `head_camera.camera_pose_in_base_link_at_torso0.xyz` (derived, printed to 4 decimals).
pub const CAMERA_AT_TORSO0: [f32; 3] = [0.0585, 0.022, 0.9782];
/// Head depth camera optical axis in base_link. src:
/// `head_camera.camera_pose_in_base_link_at_torso0.optical_axis`.
pub const CAMERA_AXIS: [f32; 3] = [0.866, 0.0, -0.5];

// ------------------------------------------------------------------------------------ servos

/// First-order servo lag of the arm joints (s), lift, flex, roll, wrist flex, wrist roll.
///
/// A documented choice, not a measured one: docs/reference/simulation.md §4 suggests 0.05–0.1 s.
/// The authors' IsaacLab PD gains (`authors_isaaclab_arm_pd`) give damping/stiffness ratios of
/// 0.11, 0.01, 0.001, 0.11 and 0 s, so no single fit exists; 0.05 s leaves about half of a step
/// change after one 30 Hz control period, and tracks a velocity-limited ramp (what `ramm_core`'s
/// rate limiter produces) with a constant lag of `v_max·τ`.
pub const ARM_TAU: [f32; ramm_core::obs::ARM_JOINTS] = [0.05; ramm_core::obs::ARM_JOINTS];
/// First-order lag of the hand motor (s), the same choice as [`ARM_TAU`]; the closing speed is
/// bounded by [`HAND_MOTOR_VELOCITY`], so open ↔ close takes about 2 s.
pub const HAND_TAU: f32 = 0.05;

// ------------------------------------------------------------------------------------ collision

/// A collision shape as the sources give it, in a link frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ShapeSpec {
    /// Capsule around the segment `a`–`b`.
    Capsule {
        /// Segment start.
        a: [f32; 3],
        /// Segment end.
        b: [f32; 3],
        /// Radius.
        r: f32,
    },
    /// Sphere.
    Sphere {
        /// Centre.
        c: [f32; 3],
        /// Radius.
        r: f32,
    },
    /// Cylinder along the link's z axis.
    Cylinder {
        /// Centre.
        c: [f32; 3],
        /// Radius.
        r: f32,
        /// Half of the height.
        half_height: f32,
    },
    /// Axis-aligned box in the link frame.
    Aabb {
        /// Minimum corner.
        min: [f32; 3],
        /// Maximum corner.
        max: [f32; 3],
    },
}

/// One collision primitive of the robot: which link carries it, what shape, and where it came
/// from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CollisionSpec {
    /// Short name, for reports ("base", "torso", ...).
    pub name: &'static str,
    /// The link frame the shape is given in.
    pub link: Link,
    /// The shape.
    pub shape: ShapeSpec,
    /// Where the numbers come from.
    pub src: &'static str,
}

/// Number of robot collision primitives.
pub const COLLISION_COUNT: usize = 14;

/// The robot's collision primitives (no self-collision pairs are needed).
///
/// Capsule and sphere fits are the authors' USD convex hulls, principal axis with a
/// 98th-percentile radius (`isaaclab_hsr_usd_collision.json`, 4 decimals, of which
/// `hsr_facts.yaml: collision` is the rounded copy). Left out on purpose: the bumper ring
/// (r 0.228 m at z 0.02–0.04 m, 8 mm outside the base cylinder), the laser, wheels and casters
/// (inside the base cylinder), the head tablet and the Xtion (inside the head capsule, up to
/// 1 cm of the Xtion's corners excepted).
pub const COLLISION: [CollisionSpec; COLLISION_COUNT] = [
    CollisionSpec {
        name: "base",
        link: Link::Base,
        shape: ShapeSpec::Cylinder { c: [0.0, 0.0, 0.3525], r: 0.22, half_height: 0.3525 },
        src: "hsr_facts base.footprint.recommended_sim_cylinder (r 0.22, z 0..0.705; mesh 0.2186, z 0.0116..0.705)",
    },
    CollisionSpec {
        name: "torso",
        link: Link::TorsoLift,
        shape: ShapeSpec::Capsule {
            a: [-0.0464, 0.0024, -0.1501],
            b: [-0.0397, 0.0058, -0.4838],
            r: 0.1112,
        },
        src: "usd_collision /hsrb/torso_lift_link/collisions/torso/mesh capsule_fit",
    },
    CollisionSpec {
        name: "head_pan",
        link: Link::HeadPan,
        shape: ShapeSpec::Sphere { c: [-0.0073, -0.0012, -0.0251], r: 0.0656 },
        src: "usd_collision /hsrb/head_pan_link/collisions/head_pan/mesh capsule_fit (a = b)",
    },
    CollisionSpec {
        name: "head",
        link: Link::HeadTilt,
        shape: ShapeSpec::Capsule {
            a: [-0.0784, -0.0041, 0.143],
            b: [-0.0399, 0.002, 0.0806],
            r: 0.1218,
        },
        src: "usd_collision /hsrb/head_tilt_link/collisions/head/mesh capsule_fit",
    },
    CollisionSpec {
        name: "shoulder",
        link: Link::ArmLift,
        shape: ShapeSpec::Capsule {
            a: [0.1143, 0.0612, -0.0312],
            b: [0.0915, 0.0014, -0.0642],
            r: 0.108,
        },
        src: "usd_collision /hsrb/arm_lift_link/collisions/shoulder/mesh capsule_fit",
    },
    CollisionSpec {
        name: "arm_flex",
        link: Link::ArmFlex,
        shape: ShapeSpec::Capsule {
            a: [-0.0025, 0.0062, 0.1657],
            b: [-0.002, -0.0047, 0.0355],
            r: 0.074,
        },
        src: "usd_collision /hsrb/arm_flex_link/collisions/arm_flex/mesh capsule_fit",
    },
    CollisionSpec {
        name: "arm_roll",
        link: Link::ArmRoll,
        shape: ShapeSpec::Sphere { c: [-0.00565, 0.00605, -0.04165], r: 0.0786 },
        src: "usd_collision /hsrb/arm_roll_link/collisions/arm_roll/mesh capsule_fit (midpoint of a, b 5 mm apart)",
    },
    CollisionSpec {
        name: "wrist_flex",
        link: Link::WristFlex,
        shape: ShapeSpec::Cylinder { c: [0.0, 0.0, 0.03], r: 0.017, half_height: 0.02 },
        src: "usd_collision /hsrb/wrist_flex_link/collisions/mesh_0/cylinder (URDF cylinder r 0.017, h 0.04)",
    },
    CollisionSpec {
        name: "wrist_roll",
        link: Link::WristRoll,
        shape: ShapeSpec::Aabb { min: [-0.0473, -0.0506, 0.0481], max: [0.0315, 0.0505, 0.1402] },
        src: "usd_collision /hsrb/wrist_ft_sensor_frame/collisions/wrist_roll/mesh aabb, mapped (x, -y, 0.0735 - z) to wrist_roll_link",
    },
    CollisionSpec {
        name: "palm",
        link: Link::WristRoll,
        shape: ShapeSpec::Aabb { min: [-0.0064, -0.03, 0.0926], max: [0.0302, 0.03, 0.1405] },
        src: "usd_collision /hsrb/wrist_ft_sensor_frame/collisions/palm/mesh aabb, mapped (x, -y, 0.0735 - z) to wrist_roll_link",
    },
    CollisionSpec {
        name: "l_proximal",
        link: Link::HandLProximal,
        shape: ShapeSpec::Capsule {
            a: [0.0188, -0.0021, 0.011],
            b: [0.0165, -0.002, 0.055],
            r: 0.0207,
        },
        src: "usd_collision /hsrb/hand_l_spring_proximal_link/collisions/l_proximal/mesh capsule_fit",
    },
    CollisionSpec {
        name: "r_proximal",
        link: Link::HandRProximal,
        shape: ShapeSpec::Capsule {
            a: [0.0178, 0.0019, 0.0145],
            b: [0.0174, 0.0019, 0.0556],
            r: 0.0209,
        },
        src: "usd_collision /hsrb/hand_r_spring_proximal_link/collisions/r_proximal/mesh capsule_fit",
    },
    CollisionSpec {
        name: "l_distal",
        link: Link::HandLDistal,
        shape: ShapeSpec::Aabb { min: [-0.0029, -0.0161, -0.004], max: [0.0364, 0.0179, 0.0391] },
        src: "usd_collision /hsrb/hand_l_distal_link/collisions/l_distal/mesh aabb (its sphere fit, r 0.0286, is looser)",
    },
    CollisionSpec {
        name: "r_distal",
        link: Link::HandRDistal,
        shape: ShapeSpec::Aabb { min: [-0.0028, -0.0179, -0.004], max: [0.0363, 0.004, 0.0392] },
        src: "usd_collision /hsrb/hand_r_distal_link/collisions/r_distal/mesh aabb (its sphere fit, r 0.0285, is looser)",
    },
];

/// Hand-palm position in base_link at all-zero joints: the rest-pose check.
/// src: `arm_rest_pose_check`.
pub const PALM_AT_ZERO: [f32; 3] = [0.158, 0.078, 0.8255];
