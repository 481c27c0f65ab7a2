//! Ray casts, AABBs and overlap tests of `geometry` against parry3d (an independent
//! implementation) on seeded random shapes, plus hand-checked cases.

mod geometry_support;

use geometry_support::{Rng, inflate, parry_cast, parry_contains, prim, to_parry, tol};
use parry3d::query::{contact, distance as parry_distance, intersection_test};
use ramm_sim::geometry::{
    Pose, Primitive, Quat, Scene, Shape, Tag, TagSet, Vec3, cast_floor, distance, overlaps,
    overlaps_floor,
};

fn kind_name(kind: usize) -> &'static str {
    ["cuboid", "cylinder", "capsule", "sphere"][kind]
}

fn random_prim(rng: &mut Rng, kind: usize, full_rotation: bool) -> Primitive {
    let rot = if full_rotation { rng.rotation() } else { rng.yaw() };
    prim(rng.shape(kind), Pose::new(rng.vec(-0.5, 0.5), rot), Tag::Obstacle)
}

/// Every shape, any rotation: our front-face cast agrees with parry's solid cast for origins
/// outside; hit/miss disagreements only on grazing rays (within 1 mm of the silhouette).
#[test]
fn ray_casts_match_parry() {
    let mut rng = Rng::new(1);
    for kind in 0..4 {
        let tolerance = if kind == 1 { tol::MM } else { tol::ANALYTIC };
        let (mut hits, mut grazing, mut worst) = (0, 0, 0.0f32);
        let mut n = 0;
        while n < 4000 {
            let p = random_prim(&mut rng, kind, n % 2 == 0);
            let origin = rng.vec(-3.0, 3.0);
            if parry_contains(&inflate_prim(&p, 1e-3), origin) {
                continue;
            }
            n += 1;
            // Aim near the shape so that about half the rays hit.
            let target = p.pose.translation + rng.vec(-0.7, 0.7);
            let dir = (target - origin).normalize();
            let ours = p.cast_ray(origin, dir, 100.0);
            let theirs = parry_cast(&p, origin, dir, 100.0);
            match (ours, theirs) {
                (Some(a), Some(b)) => {
                    hits += 1;
                    worst = worst.max((a - b).abs());
                    assert!(
                        (a - b).abs() <= tolerance,
                        "{}: {a} vs parry {b}, {p:?} {origin:?} {dir:?}",
                        kind_name(kind)
                    );
                }
                (None, None) => {}
                _ => {
                    let grown = inflate_prim(&p, 1e-3).cast_ray(origin, dir, 100.0);
                    let shrunk = inflate_prim(&p, -1e-3).cast_ray(origin, dir, 100.0);
                    assert!(
                        grown.is_some() && shrunk.is_none(),
                        "{}: ours {ours:?} parry {theirs:?} on a non-grazing ray, {p:?} {origin} {dir}",
                        kind_name(kind)
                    );
                    grazing += 1;
                }
            }
        }
        assert!(hits > 600, "{}: only {hits} hits", kind_name(kind));
        assert!(grazing < 40, "{}: {grazing} grazing disagreements", kind_name(kind));
        eprintln!("{}: {hits} hits, worst |Δt| {worst:e} m, {grazing} grazing", kind_name(kind));
    }
}

fn inflate_prim(p: &Primitive, delta: f32) -> Primitive {
    Primitive { shape: inflate(p.shape, delta), ..*p }
}

/// A ray that starts inside a primitive does not hit it; one from outside hits the near face.
#[test]
fn front_faces_only() {
    let shapes = [
        Shape::Cuboid { half: Vec3::new(0.5, 0.3, 0.2) },
        Shape::Cylinder { radius: 0.3, half_height: 0.4 },
        Shape::Capsule { radius: 0.2, half_length: 0.3 },
        Shape::Sphere { radius: 0.4 },
    ];
    for shape in shapes {
        let p = prim(shape, Pose::from_translation(Vec3::new(0.0, 0.0, 1.0)), Tag::Robot);
        for dir in [Vec3::X, Vec3::Y, Vec3::Z, -Vec3::Z, Vec3::new(1.0, 1.0, 1.0).normalize()] {
            assert_eq!(p.cast_ray(Vec3::new(0.0, 0.0, 1.0), dir, 10.0), None, "{shape:?} {dir}");
        }
        // From 2 m away along -x: the near face at x = -extent.
        let t = p.cast_ray(Vec3::new(-2.0, 0.0, 1.0), Vec3::X, 10.0).unwrap();
        let extent = shape.support_extent(Vec3::X);
        assert!((t - (2.0 - extent)).abs() < 1e-6, "{shape:?}: {t}");
        // Beyond t_max: no hit; behind: no hit.
        assert_eq!(p.cast_ray(Vec3::new(-2.0, 0.0, 1.0), Vec3::X, 1.0), None);
        assert_eq!(p.cast_ray(Vec3::new(-2.0, 0.0, 1.0), -Vec3::X, 10.0), None);
    }
}

#[test]
fn floor_is_hit_from_above_only() {
    let down = Vec3::new(0.6, 0.0, -0.8);
    assert_eq!(cast_floor(Vec3::new(0.0, 0.0, 0.8), down, 10.0), Some(1.0));
    assert_eq!(cast_floor(Vec3::new(0.0, 0.0, 0.8), down, 0.5), None);
    assert_eq!(cast_floor(Vec3::new(0.0, 0.0, 0.8), -down, 10.0), None);
    assert_eq!(cast_floor(Vec3::new(0.0, 0.0, -0.1), down, 10.0), None);
    assert_eq!(cast_floor(Vec3::new(0.0, 0.0, 1.0), Vec3::X, 10.0), None);
}

/// The scene's nearest hit equals the brute-force minimum over parry casts and the floor, and
/// respects the tag filter.
#[test]
fn scene_nearest_hit_matches_parry() {
    let mut rng = Rng::new(7);
    let tags = [Tag::Wall, Tag::Obstacle, Tag::MovingCylinder, Tag::Robot];
    let mut checked = 0;
    for _ in 0..200 {
        let mut scene = Scene::default();
        for _ in 0..12 {
            let kind = rng.below(4);
            let full = rng.below(2) == 0;
            let mut p = random_prim(&mut rng, kind, full);
            p.pose.translation =
                Vec3::new(rng.range(-3.0, 3.0), rng.range(-3.0, 3.0), rng.range(0.0, 1.5));
            p.tag = tags[rng.below(4)];
            scene.prims.push(p);
        }
        let filter = if rng.below(2) == 0 { TagSet::ALL } else { TagSet::ALL.without(Tag::Robot) };
        for _ in 0..50 {
            let origin =
                Vec3::new(rng.range(-3.0, 3.0), rng.range(-3.0, 3.0), rng.range(0.05, 2.0));
            if scene.prims.iter().any(|p| parry_contains(&inflate_prim(p, 1e-3), origin)) {
                continue;
            }
            let dir = rng.unit_vec();
            let ours = scene.cast_ray_filtered(origin, dir, 20.0, filter);
            let mut want: Option<(f32, Tag)> =
                cast_floor(origin, dir, 20.0).map(|t| (t, Tag::Floor));
            for p in scene.prims.iter().filter(|p| filter.contains(p.tag)) {
                if let Some(t) = parry_cast(p, origin, dir, 20.0)
                    && want.is_none_or(|(b, _)| t < b)
                {
                    want = Some((t, p.tag));
                }
            }
            match (ours, want) {
                (Some(h), Some((t, _))) => {
                    assert!((h.t - t).abs() <= tol::MM, "{} vs {t}", h.t);
                    assert!(filter.contains(h.tag));
                    checked += 1;
                }
                (None, None) => {}
                (a, b) => {
                    // Grazing only: the answer must flip under a 1 mm change of the shapes.
                    let grown = Scene {
                        prims: scene.prims.iter().map(|p| inflate_prim(p, 1e-3)).collect(),
                    };
                    let shrunk = Scene {
                        prims: scene.prims.iter().map(|p| inflate_prim(p, -1e-3)).collect(),
                    };
                    let g = grown.cast_ray_filtered(origin, dir, 20.0, filter).map(|h| h.t);
                    let s = shrunk.cast_ray_filtered(origin, dir, 20.0, filter).map(|h| h.t);
                    assert_ne!(g, s, "non-grazing disagreement {a:?} vs {b:?}");
                }
            }
        }
    }
    assert!(checked > 3000, "{checked}");
}

/// AABBs are tight: they equal parry's to rounding.
#[test]
fn aabbs_match_parry() {
    let mut rng = Rng::new(3);
    for i in 0..2000 {
        let p = random_prim(&mut rng, i % 4, true);
        let (pose, shape) = to_parry(&p);
        let theirs = shape.compute_aabb(&pose);
        let ours = p.aabb();
        for k in 0..3 {
            assert!((ours.min[k] - theirs.mins[k]).abs() < 1e-5, "{p:?}: {ours:?} vs {theirs:?}");
            assert!((ours.max[k] - theirs.maxs[k]).abs() < 1e-5, "{p:?}: {ours:?} vs {theirs:?}");
        }
    }
}

/// What parry says about a pair: `Some(true)` penetrating by more than 1 mm, `Some(false)`
/// separated by more than 1 mm, `None` in between (too close to call for either side).
fn parry_verdict(a: &Primitive, b: &Primitive) -> Option<bool> {
    let (pa, sa) = to_parry(a);
    let (pb, sb) = to_parry(b);
    // parry's cylinder queries are GJK-based: near a rim its distance can be off by mm while its
    // intersection test is right (seen: distance 2.3 mm, intersecting, true gap -0.2 mm). Only
    // pairs where parry's queries agree with each other and with a 1 mm margin are decided.
    let inter = intersection_test(&pa, sa.as_ref(), &pb, sb.as_ref()).unwrap().intersecting;
    let d = parry_distance(&pa, sa.as_ref(), &pb, sb.as_ref()).unwrap().distance;
    if d > tol::MM {
        return (!inter).then_some(false);
    }
    let c = contact(&pa, sa.as_ref(), &pb, sb.as_ref(), 0.0).unwrap();
    match c {
        Some(c) if c.dist < -tol::MM && inter => Some(true),
        _ => None,
    }
}

/// Every pair of shapes, full rotations and the axis-aligned special cases (vertical cylinders,
/// yawed boxes): our overlap test agrees with parry wherever parry's answer is clear by 1 mm.
#[test]
fn overlaps_match_parry() {
    let mut rng = Rng::new(11);
    for ka in 0..4 {
        for kb in ka..4 {
            let (mut decided, mut yes, mut close) = (0, 0, 0);
            for i in 0..3000 {
                // Half the pairs fully rotated, half yaw-only (upright cylinders and boxes).
                let full = i % 2 == 0;
                let a = random_prim(&mut rng, ka, full);
                let mut b = random_prim(&mut rng, kb, full);
                let reach = a.shape.bounding_radius() + b.shape.bounding_radius();
                b.pose.translation = a.pose.translation + rng.vec(-reach, reach) * 0.8;
                let ours = overlaps(&a, &b);
                assert_eq!(ours, overlaps(&b, &a), "asymmetric: {a:?} {b:?}");
                match parry_verdict(&a, &b) {
                    Some(want) => {
                        assert_eq!(ours, want, "{}-{}: {a:?} {b:?}", kind_name(ka), kind_name(kb));
                        decided += 1;
                        yes += want as usize;
                    }
                    None => close += 1,
                }
            }
            eprintln!(
                "{}-{}: {decided} decided ({yes} overlapping), {close} within 1 mm",
                kind_name(ka),
                kind_name(kb)
            );
            assert!(
                decided > 2700 && yes > 300 && decided - yes > 300,
                "{}-{}: poor coverage",
                kind_name(ka),
                kind_name(kb)
            );
        }
    }
}

/// Near-touching configurations built by hand: gaps of 2 mm are separated, 2 mm penetrations
/// overlap, for the closed-form paths and the GJK fallback (a tilted cylinder).
#[test]
fn overlaps_near_contact() {
    let box_ = prim(Shape::Cuboid { half: Vec3::new(0.5, 0.5, 0.5) }, Pose::IDENTITY, Tag::Wall);
    let tilt = Quat::from_rotation_y(0.7);
    let cases: [(Shape, Quat, f32); 5] = [
        (Shape::Sphere { radius: 0.1 }, Quat::IDENTITY, 0.1),
        (Shape::Capsule { radius: 0.1, half_length: 0.3 }, Quat::IDENTITY, 0.1),
        (Shape::Cylinder { radius: 0.1, half_height: 0.3 }, Quat::IDENTITY, 0.1),
        (Shape::Cuboid { half: Vec3::new(0.1, 0.1, 0.3) }, Quat::IDENTITY, 0.1),
        // A cylinder tilted about y: its lowest x reach is r cos θ + h sin θ.
        (
            Shape::Cylinder { radius: 0.1, half_height: 0.3 },
            tilt,
            0.1 * 0.7f32.cos() + 0.3 * 0.7f32.sin(),
        ),
    ];
    for (shape, rot, reach) in cases {
        for (gap, want) in [(2e-3, false), (-2e-3, true), (0.05, false), (-0.05, true)] {
            let p = prim(shape, Pose::new(Vec3::new(0.5 + reach + gap, 0.0, 0.0), rot), Tag::Robot);
            assert_eq!(overlaps(&p, &box_), want, "{shape:?} gap {gap}");
        }
    }
    // Cylinder on cylinder, vertical, side by side and stacked.
    let c = Shape::Cylinder { radius: 0.2, half_height: 0.3 };
    let at = |x: f32, z: f32| prim(c, Pose::from_translation(Vec3::new(x, 0.0, z)), Tag::Obstacle);
    assert!(overlaps(&at(0.0, 0.0), &at(0.399, 0.0)));
    assert!(!overlaps(&at(0.0, 0.0), &at(0.401, 0.0)));
    assert!(overlaps(&at(0.0, 0.0), &at(0.0, 0.599)));
    assert!(!overlaps(&at(0.0, 0.0), &at(0.0, 0.601)));
}

/// Reference separation of a sphere or capsule `a` from `b`: parry's analytic point distance to
/// `b`, minimised over `a`'s segment by two-level dense sampling (error ≪ 0.1 mm), minus `a`'s
/// radius. (parry's own GJK `distance` was seen 2.6 mm off at 0.6 m for a capsule–cuboid pair.)
fn reference_distance(a: &Primitive, b: &Primitive) -> f32 {
    let (pb, sb) = to_parry(b);
    let (r, hl) = match a.shape {
        Shape::Sphere { radius } => (radius, 0.0),
        Shape::Capsule { radius, half_length } => (radius, half_length),
        _ => unreachable!(),
    };
    let axis = a.pose.rotation * Vec3::new(0.0, 0.0, hl);
    let (p, q) = (a.pose.translation - axis, a.pose.translation + axis);
    let f = |s: f32| sb.distance_to_point(&pb, geometry_support::pv(p + (q - p) * s), true);
    let n = 200;
    let (mut best, mut at) = (f32::INFINITY, 0.0);
    for i in 0..=n {
        let s = i as f32 / n as f32;
        let v = f(s);
        if v < best {
            (best, at) = (v, s);
        }
    }
    for i in 0..=n {
        let s = (at + (i as f32 / n as f32 - 0.5) * 2.0 / n as f32).max(0.0).min(1.0);
        best = best.min(f(s));
    }
    (best - r).max(0.0)
}

/// `distance` for sphere and capsule pairs against the reference above.
#[test]
fn distances_match_reference() {
    let mut rng = Rng::new(5);
    for ka in 2..4 {
        for kb in 0..4 {
            let mut worst = 0.0f32;
            for i in 0..300 {
                let a = random_prim(&mut rng, ka, i % 2 == 0);
                let mut b = random_prim(&mut rng, kb, i % 2 == 0);
                let reach = a.shape.bounding_radius() + b.shape.bounding_radius();
                b.pose.translation = a.pose.translation + rng.vec(-reach, reach);
                let ours = distance(&a, &b).expect("sphere/capsule pairs have a distance");
                assert_eq!(ours, distance(&b, &a).unwrap());
                let want = reference_distance(&a, &b);
                worst = worst.max((ours - want).abs());
                assert!(
                    (ours - want).abs() <= tol::ANALYTIC,
                    "{}-{}: {ours} vs {want}: {a:?} {b:?}",
                    kind_name(ka),
                    kind_name(kb)
                );
            }
            eprintln!("distance {}-{}: worst |Δ| {worst:e} m", kind_name(ka), kind_name(kb));
        }
    }
    let cyl = prim(Shape::Cylinder { radius: 0.1, half_height: 0.1 }, Pose::IDENTITY, Tag::Wall);
    assert_eq!(distance(&cyl, &cyl), None);
}

#[test]
fn floor_overlap_and_first_overlap() {
    let ball = |z: f32| {
        prim(
            Shape::Sphere { radius: 0.1 },
            Pose::from_translation(Vec3::new(0.0, 0.0, z)),
            Tag::Robot,
        )
    };
    assert!(overlaps_floor(&ball(0.1)));
    assert!(!overlaps_floor(&ball(0.1001)));
    let scene = Scene {
        prims: vec![
            prim(
                Shape::Cuboid { half: Vec3::splat(0.2) },
                Pose::from_translation(Vec3::new(2.0, 0.0, 0.2)),
                Tag::Wall,
            ),
            prim(
                Shape::Cylinder { radius: 0.15, half_height: 0.2 },
                Pose::from_translation(Vec3::new(0.2, 0.0, 0.5)),
                Tag::MovingCylinder,
            ),
            prim(
                Shape::Cuboid { half: Vec3::splat(0.2) },
                Pose::from_translation(Vec3::new(0.0, 0.2, 0.5)),
                Tag::Obstacle,
            ),
        ],
    };
    let probe = ball(0.5);
    assert_eq!(scene.first_overlap(&probe, TagSet::ALL), Some(1));
    assert_eq!(scene.first_overlap(&probe, TagSet::ALL.without(Tag::MovingCylinder)), Some(2));
    assert_eq!(scene.first_overlap(&probe, TagSet::only(Tag::Wall)), None);
}
