//! The hard-coded HSR forward kinematics against an independent one built, in f64, from the URDF
//! itself (`sim-host/assets/hsr/hsrb4s.urdf`, parsed with roxmltree), and against the check values
//! in `sim-host/assets/hsr/hsr_facts.yaml`.

use std::collections::HashMap;

use glam::{DQuat, DVec3, EulerRot, Vec3};
use proptest::prelude::*;
use ramm_core::action::HSR;
use ramm_sim::geometry::Pose;
use ramm_sim::robot::{ArmJoints, Link, LinkPoses, forward, hsr};

/// f32 FK against the f64 URDF chain: a handful of f32 roundings over ~1 m of chain.
const URDF_TOL_M: f64 = 1e-5;
/// The same, for the angle between the two rotations.
const URDF_TOL_RAD: f64 = 1e-5;
/// Against the derived numbers in `hsr_facts.yaml`, printed to 4 decimals (±0.5e-4) and derived
/// with the tilt rounded to −0.5236.
const FACTS_TOL: f32 = 1.5e-4;

fn urdf_path() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/hsr/hsrb4s.urdf")
}

#[derive(Clone, Debug)]
struct Joint {
    name: String,
    kind: String,
    parent: String,
    xyz: DVec3,
    rot: DQuat,
    axis: DVec3,
    mimic: Option<(String, f64, f64)>,
}

/// The URDF's joints keyed by child link.
struct Urdf {
    by_child: HashMap<String, Joint>,
}

fn triple(s: Option<&str>, default: [f64; 3]) -> DVec3 {
    match s {
        None => DVec3::from_array(default),
        Some(s) => {
            let v: Vec<f64> = s.split_whitespace().map(|t| t.parse().unwrap()).collect();
            assert_eq!(v.len(), 3, "bad triple {s:?}");
            DVec3::new(v[0], v[1], v[2])
        }
    }
}

impl Urdf {
    fn load() -> Self {
        let text = std::fs::read_to_string(urdf_path())
            .unwrap_or_else(|e| panic!("{}: {e}", urdf_path().display()));
        let doc = roxmltree::Document::parse(&text).unwrap();
        let mut by_child = HashMap::new();
        for j in doc.root_element().children().filter(|n| n.has_tag_name("joint")) {
            let child_el = |tag: &str| j.children().find(|n| n.has_tag_name(tag));
            let origin = child_el("origin");
            let xyz = triple(origin.and_then(|o| o.attribute("xyz")), [0.0; 3]);
            let rpy = triple(origin.and_then(|o| o.attribute("rpy")), [0.0; 3]);
            // URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll).
            let rot = DQuat::from_euler(EulerRot::ZYX, rpy.z, rpy.y, rpy.x);
            let axis = triple(child_el("axis").and_then(|a| a.attribute("xyz")), [1.0, 0.0, 0.0]);
            let mimic = child_el("mimic").map(|m| {
                let f = |k: &str, d: f64| m.attribute(k).map_or(d, |v| v.parse().unwrap());
                (m.attribute("joint").unwrap().to_string(), f("multiplier", 1.0), f("offset", 0.0))
            });
            let joint = Joint {
                name: j.attribute("name").unwrap().to_string(),
                kind: j.attribute("type").unwrap().to_string(),
                parent: child_el("parent").unwrap().attribute("link").unwrap().to_string(),
                xyz,
                rot,
                axis: axis.normalize(),
                mimic,
            };
            let child = child_el("child").unwrap().attribute("link").unwrap().to_string();
            by_child.insert(child, joint);
        }
        Self { by_child }
    }

    /// Independent joint values: the arm and hand from `q`, the head as the authors fix it
    /// (pan 0, tilt 30° down), passive joints 0, mimics from the URDF's `<mimic>`.
    fn value(&self, joint: &Joint, q: &ArmJoints) -> f64 {
        if let Some((src, mult, offset)) = &joint.mimic {
            let src = self.by_child.values().find(|j| &j.name == src).unwrap();
            return mult * self.value(src, q) + offset;
        }
        let arm = |i: usize| f64::from(q.arm[i]);
        match joint.name.as_str() {
            "arm_lift_joint" => arm(0),
            "arm_flex_joint" => arm(1),
            "arm_roll_joint" => arm(2),
            "wrist_flex_joint" => arm(3),
            "wrist_roll_joint" => arm(4),
            "hand_motor_joint" => f64::from(q.hand_motor),
            "head_pan_joint" => 0.0,
            "head_tilt_joint" => -std::f64::consts::PI / 6.0,
            _ => 0.0,
        }
    }

    /// The pose of `link` in base_link.
    fn pose(&self, link: &str, q: &ArmJoints) -> (DVec3, DQuat) {
        if link == "base_link" {
            return (DVec3::ZERO, DQuat::IDENTITY);
        }
        let j = self.by_child.get(link).unwrap_or_else(|| panic!("no joint to {link}"));
        let (pt, pr) = self.pose(&j.parent, q);
        let v = self.value(j, q);
        let (lt, lr) = match j.kind.as_str() {
            "revolute" | "continuous" => (j.xyz, j.rot * DQuat::from_axis_angle(j.axis, v)),
            "prismatic" => (j.xyz + j.rot * (j.axis * v), j.rot),
            "fixed" => (j.xyz, j.rot),
            k => panic!("joint type {k}"),
        };
        (pt + pr * lt, pr * lr)
    }

    /// The pose of `link` (a [`Link`]); `ee_tcp` is the authors' palm + 0.065 z.
    fn link_pose(&self, link: Link, q: &ArmJoints) -> (DVec3, DQuat) {
        if link == Link::EeTcp {
            let (t, r) = self.pose("hand_palm_link", q);
            return (t + r * DVec3::new(0.0, 0.0, 0.065), r);
        }
        self.pose(link.urdf_name(), q)
    }
}

fn compare(urdf: &Urdf, q: &ArmJoints) -> Result<(), String> {
    let fk = LinkPoses::at(q);
    for link in Link::ALL {
        let (t, r) = urdf.link_pose(link, q);
        let p: &Pose = fk.get(link);
        let dt = (p.translation.as_dvec3() - t).length();
        let dr = p.rotation.as_dquat().normalize().angle_between(r.normalize());
        if dt > URDF_TOL_M || dr > URDF_TOL_RAD {
            return Err(format!("{link:?} at {q:?}: |Δt| {dt:.2e} m, Δθ {dr:.2e} rad"));
        }
    }
    Ok(())
}

#[test]
fn urdf_resolves_beside_the_checkout() {
    assert!(urdf_path().is_file(), "{} missing", urdf_path().display());
}

#[test]
fn palm_at_zero_joints_is_the_rest_pose_check() {
    let fk = LinkPoses::at(&ArmJoints::ZERO);
    let want = Vec3::from_array(hsr::PALM_AT_ZERO);
    let got = fk.hand_palm().translation;
    assert!((got - want).abs().max_element() < 1e-6, "{got:?} vs {want:?}");
    // TCP 0.065 m further along the palm's z, which points up at zero joints.
    let tcp = fk.ee_tcp().translation;
    assert!((tcp - (want + Vec3::new(0.0, 0.0, 0.065))).abs().max_element() < 1e-6, "{tcp:?}");
}

#[test]
fn camera_pose_matches_the_facts_and_rises_with_the_torso() {
    for lift in [0.0, 0.3, 0.69] {
        let fk = LinkPoses::at(&ArmJoints::new([lift, 0.0, 0.0, 0.0, 0.0], 0.0));
        let cam = fk.camera_optical();
        let want = Vec3::from_array(hsr::CAMERA_AT_TORSO0) + Vec3::new(0.0, 0.0, 0.5 * lift);
        assert!((cam.translation - want).abs().max_element() < FACTS_TOL, "{cam:?}");
        // Optical z is the viewing axis, 30° below horizontal; image x points right (−y).
        let axis = cam.transform_vector(Vec3::Z);
        let want_axis = Vec3::from_array(hsr::CAMERA_AXIS);
        assert!((axis - want_axis).abs().max_element() < FACTS_TOL, "{axis:?}");
        let right = cam.transform_vector(Vec3::X);
        assert!((right - Vec3::NEG_Y).abs().max_element() < 1e-6, "{right:?}");
    }
}

#[test]
fn torso_mimics_half_the_lift() {
    let fk = LinkPoses::at(&ArmJoints::new([0.6, -1.0, 0.5, 0.2, 0.1], 0.3));
    let z = fk.get(Link::TorsoLift).translation.z;
    assert!((z - (0.752 + 0.3)).abs() < 1e-6, "{z}");
}

#[test]
fn zero_and_limit_configurations_match_the_urdf() {
    let urdf = Urdf::load();
    let (lo, hi) = (HSR.joint_lower, HSR.joint_upper);
    for q in [
        ArmJoints::ZERO,
        ArmJoints::new(lo, hsr::HAND_MOTOR_LOWER),
        ArmJoints::new(hi, hsr::HAND_MOTOR_UPPER),
        ArmJoints::new([0.3, -std::f32::consts::FRAC_PI_2, 0.0, 0.0, 0.0], 0.75), // the authors' init pose
    ] {
        compare(&urdf, &q).unwrap();
    }
}

fn config() -> impl Strategy<Value = ArmJoints> {
    let r = |j: usize| HSR.joint_lower[j]..=HSR.joint_upper[j];
    (r(0), r(1), r(2), r(3), r(4), hsr::HAND_MOTOR_LOWER..=hsr::HAND_MOTOR_UPPER)
        .prop_map(|(a, b, c, d, e, h)| ArmJoints::new([a, b, c, d, e], h))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn random_configurations_match_the_urdf(q in config()) {
        thread_local!(static URDF: Urdf = Urdf::load());
        URDF.with(|u| compare(u, &q)).map_err(TestCaseError::fail)?;
    }
}

#[test]
fn forward_overwrites_every_link() {
    let q = ArmJoints::new([0.5, -2.0, 1.0, -1.0, 2.0], 1.0);
    let mut stale = LinkPoses::at(&ArmJoints::ZERO);
    forward(&q, &mut stale);
    assert_eq!(stale, LinkPoses::at(&q));
}
