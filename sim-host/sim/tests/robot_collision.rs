//! The robot's collision primitives: source shapes, placement in the world, no allocation after
//! warm-up.

use glam::{Quat, Vec3};
use ramm_sim::geometry::{Pose, Primitive, Shape, Tag};
use ramm_sim::robot::hsr::{COLLISION, ShapeSpec};
use ramm_sim::robot::{ArmJoints, Link, LinkPoses, Planar, RobotBody};

/// Placement is a few f32 pose products at ≤ 10 m from the origin.
const PLACE_TOL_M: f32 = 1e-5;

/// The world-frame segment ends (capsule), centre (sphere, box) or axis ends (cylinder).
fn ends(p: &Primitive) -> (Vec3, Vec3) {
    let h = match p.shape {
        Shape::Capsule { half_length, .. } => half_length,
        Shape::Cylinder { half_height, .. } => half_height,
        Shape::Sphere { .. } | Shape::Cuboid { .. } => 0.0,
    };
    (
        p.pose.transform_point(Vec3::new(0.0, 0.0, -h)),
        p.pose.transform_point(Vec3::new(0.0, 0.0, h)),
    )
}

fn world(body: &RobotBody, base: &Pose, q: &ArmJoints) -> Vec<Primitive> {
    let mut out = Vec::new();
    body.append_world(base, &LinkPoses::at(q), &mut out);
    out
}

#[test]
fn the_list_is_the_documented_one() {
    let body = RobotBody::hsr();
    let names: Vec<_> = body.shapes().iter().map(|s| s.name).collect();
    assert_eq!(
        names,
        [
            "base",
            "torso",
            "head_pan",
            "head",
            "shoulder",
            "arm_flex",
            "arm_roll",
            "wrist_flex",
            "wrist_roll",
            "palm",
            "l_proximal",
            "r_proximal",
            "l_distal",
            "r_distal"
        ]
    );
    let radius = |name: &str| match body.shapes().iter().find(|s| s.name == name).unwrap().shape {
        Shape::Capsule { radius, .. }
        | Shape::Cylinder { radius, .. }
        | Shape::Sphere { radius } => radius,
        Shape::Cuboid { .. } => f32::NAN,
    };
    // docs/reference/simulation.md §1's list (rounded there).
    for (name, r) in [
        ("base", 0.22),
        ("torso", 0.111),
        ("head", 0.122),
        ("shoulder", 0.108),
        ("arm_flex", 0.074),
        ("arm_roll", 0.079),
        ("wrist_flex", 0.017),
        ("l_proximal", 0.021),
        ("r_proximal", 0.021),
    ] {
        assert!((radius(name) - r).abs() < 6e-4, "{name}: {}", radius(name));
    }
    assert!(COLLISION.iter().all(|s| !s.src.is_empty()));
}

#[test]
fn base_cylinder_stands_on_the_floor_under_the_base_pose() {
    let body = RobotBody::hsr();
    let base = Planar::new(2.0, -1.0, 0.8).pose();
    let prims = world(&body, &base, &ArmJoints::ZERO);
    assert_eq!(body.shapes()[RobotBody::BASE].name, "base");
    let (lo, hi) = ends(&prims[RobotBody::BASE]);
    assert!((lo - Vec3::new(2.0, -1.0, 0.0)).length() < PLACE_TOL_M, "{lo:?}");
    assert!((hi - Vec3::new(2.0, -1.0, 0.705)).length() < PLACE_TOL_M, "{hi:?}");
    assert!(prims.iter().all(|p| p.tag == Tag::Robot));
}

#[test]
fn every_primitive_follows_its_link() {
    // Each source shape, mapped by hand through its link's pose, lands where write_world puts it.
    let body = RobotBody::hsr();
    let base = Pose::new(Vec3::new(-3.0, 4.0, 0.0), Quat::from_rotation_z(-2.5));
    let q = ArmJoints::new([0.4, -1.2, 0.7, -0.9, 1.8], 0.6);
    let links = LinkPoses::at(&q);
    let prims = world(&body, &base, &q);
    assert_eq!(prims.len(), RobotBody::COUNT);
    for (spec, p) in COLLISION.iter().zip(&prims) {
        let to_world =
            |v: [f32; 3]| base.mul(links.get(spec.link)).transform_point(Vec3::from_array(v));
        let (a, b) = ends(p);
        match spec.shape {
            ShapeSpec::Capsule { a: sa, b: sb, .. } => {
                // The segment may come out reversed; either orientation is the same capsule.
                let (wa, wb) = (to_world(sa), to_world(sb));
                let d = (a - wa)
                    .length()
                    .max((b - wb).length())
                    .min((a - wb).length().max((b - wa).length()));
                assert!(d < PLACE_TOL_M, "{}: {d}", spec.name);
            }
            ShapeSpec::Sphere { c, .. } | ShapeSpec::Cylinder { c, .. } => {
                assert!((0.5 * (a + b) - to_world(c)).length() < PLACE_TOL_M, "{}", spec.name);
            }
            ShapeSpec::Aabb { min, max } => {
                let c = [0.5 * (min[0] + max[0]), 0.5 * (min[1] + max[1]), 0.5 * (min[2] + max[2])];
                assert!((a - to_world(c)).length() < PLACE_TOL_M, "{}", spec.name);
                let link_rot = base.rotation * links.get(spec.link).rotation;
                assert!(
                    p.pose.rotation.angle_between(link_rot) < 1e-5,
                    "{}: box is link-aligned",
                    spec.name
                );
            }
        }
    }
}

#[test]
fn hand_primitives_sit_at_the_palm() {
    // At zero joints the arm points up; the palm box tops out at the palm origin, the fingers
    // hang above it (palm z is up).
    let body = RobotBody::hsr();
    let q = ArmJoints::new([0.0; 5], 1.24);
    let links = LinkPoses::at(&q);
    let prims = world(&body, &Pose::IDENTITY, &q);
    let palm_origin = links.hand_palm().translation;
    let palm_box = &prims[9];
    assert!((palm_box.pose.translation.z + 0.024 - palm_origin.z).abs() < 1e-3, "{palm_box:?}");
    for (p, s) in prims.iter().zip(body.shapes()).skip(10) {
        assert!(p.pose.translation.z > palm_origin.z - 0.03, "{}", s.name);
    }
    // Open fingers sit on either side of the palm's y.
    let y = |link: Link| links.get(link).translation.y - palm_origin.y;
    assert!(y(Link::HandLDistal) * y(Link::HandRDistal) < 0.0);
}

#[test]
fn no_allocation_after_warm_up() {
    let body = RobotBody::hsr();
    let mut links = LinkPoses::new();
    let mut prims: Vec<Primitive> = Vec::with_capacity(20 + RobotBody::COUNT);
    prims.extend(std::iter::repeat_n(
        Primitive {
            pose: Pose::IDENTITY,
            shape: Shape::Sphere { radius: 1.0 },
            tag: Tag::Obstacle,
        },
        20,
    ));
    let (ptr, cap) = (prims.as_ptr(), prims.capacity());
    for k in 0..100 {
        let q = ArmJoints::new([0.005 * k as f32, -0.02 * k as f32, 0.0, 0.0, 0.0], 0.0);
        ramm_sim::robot::forward(&q, &mut links);
        prims.truncate(20);
        body.append_world(&Pose::IDENTITY, &links, &mut prims);
        assert_eq!(
            (prims.as_ptr(), prims.capacity(), prims.len()),
            (ptr, cap, 20 + RobotBody::COUNT)
        );
    }
    let mut slice = [prims[0]; RobotBody::COUNT];
    assert_eq!(body.write_world(&Pose::IDENTITY, &links, &mut slice), RobotBody::COUNT);
    assert_eq!(&slice[..], &prims[20..]);
    let mut short = [prims[0]; 3];
    assert_eq!(body.write_world(&Pose::IDENTITY, &links, &mut short), 3);
}
