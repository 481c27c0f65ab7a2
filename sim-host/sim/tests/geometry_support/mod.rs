//! Shared by `tests/geometry.rs` and `tests/sensors.rs`: a seeded RNG, random poses and shapes,
//! and the same primitives built as parry3d shapes (the independent reference).
#![allow(dead_code)]

use parry3d::math::{Pose as PPose, Rot3 as PQuat, Vec3 as PVec3};
use parry3d::query::Ray as PRay;
use parry3d::shape::{Ball, Capsule, Cuboid, Cylinder, SharedShape};
use ramm_sim::geometry::{Pose, Primitive, Quat, Shape, Tag, Vec3};

/// Named tolerance tiers, metres.
pub mod tol {
    /// Against parry where both sides are analytic (boxes, spheres, capsules): f32 rounding.
    pub const ANALYTIC: f32 = 1e-4;
    /// Against parry's iterative (GJK / support-map) queries, e.g. cylinder ray casts: the
    /// simulator's 1 mm accuracy contract.
    pub const MM: f32 = 1e-3;
}

/// Test-scene sampling on the shipped weights' SplitMix64 stream: small, seeded, deterministic.
pub struct Rng(ramm_weights::untrained::SplitMix64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(ramm_weights::untrained::SplitMix64::new(seed))
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }
    /// U[0, 1).
    pub fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
    /// U[lo, hi).
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
    /// A uniformly random rotation (Shoemake).
    pub fn rotation(&mut self) -> Quat {
        let (u1, u2, u3) =
            (self.unit(), self.unit() * std::f32::consts::TAU, self.unit() * std::f32::consts::TAU);
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        Quat::from_xyzw(a * u2.sin(), a * u2.cos(), b * u3.sin(), b * u3.cos()).normalize()
    }
    pub fn yaw(&mut self) -> Quat {
        Quat::from_rotation_z(self.range(-3.2, 3.2))
    }
    pub fn unit_vec(&mut self) -> Vec3 {
        loop {
            let v = Vec3::new(self.range(-1.0, 1.0), self.range(-1.0, 1.0), self.range(-1.0, 1.0));
            let l = v.length();
            if l > 0.1 && l <= 1.0 {
                return v / l;
            }
        }
    }
    pub fn vec(&mut self, lo: f32, hi: f32) -> Vec3 {
        Vec3::new(self.range(lo, hi), self.range(lo, hi), self.range(lo, hi))
    }
    /// A random shape of the given kind (0 cuboid, 1 cylinder, 2 capsule, 3 sphere), sizes 2–60 cm.
    pub fn shape(&mut self, kind: usize) -> Shape {
        match kind {
            0 => Shape::Cuboid {
                half: Vec3::new(
                    self.range(0.02, 0.6),
                    self.range(0.02, 0.6),
                    self.range(0.02, 0.6),
                ),
            },
            1 => Shape::Cylinder {
                radius: self.range(0.02, 0.5),
                half_height: self.range(0.02, 0.6),
            },
            2 => {
                Shape::Capsule { radius: self.range(0.02, 0.4), half_length: self.range(0.0, 0.6) }
            }
            _ => Shape::Sphere { radius: self.range(0.02, 0.5) },
        }
    }
}

pub fn pv(v: Vec3) -> PVec3 {
    PVec3::new(v.x, v.y, v.z)
}

/// The primitive as a parry shape and pose (parry's cylinder runs along y: rotate it onto z).
pub fn to_parry(p: &Primitive) -> (PPose, SharedShape) {
    let q = p.pose.rotation;
    let q = match p.shape {
        Shape::Cylinder { .. } => q * Quat::from_rotation_x(std::f32::consts::FRAC_PI_2),
        _ => q,
    };
    let pose =
        PPose::from_parts(pv(p.pose.translation), PQuat::from_xyzw(q.x, q.y, q.z, q.w).normalize());
    let shape = match p.shape {
        Shape::Cuboid { half } => SharedShape::new(Cuboid::new(pv(half))),
        Shape::Cylinder { radius, half_height } => {
            SharedShape::new(Cylinder::new(half_height, radius))
        }
        Shape::Capsule { radius, half_length } => {
            SharedShape::new(Capsule::new_z(half_length, radius))
        }
        Shape::Sphere { radius } => SharedShape::new(Ball::new(radius)),
    };
    (pose, shape)
}

/// parry's solid ray cast (entry distance for origins outside).
///
/// parry casts rays on cylinders iteratively (support-map GJK ray cast); its entry can be off by
/// more than 1 mm (seen: 1.02 mm at 3.5 m, where the exact entry is 2 µm from ours). For
/// cylinders the entry is therefore refined with parry's *analytic* point query: the first
/// inside sample within ±5 mm of parry's entry (0.25 mm steps), then bisection on
/// `contains_point`. Chords shorter than a step keep parry's value.
pub fn parry_cast(p: &Primitive, origin: Vec3, dir: Vec3, t_max: f32) -> Option<f32> {
    let (pose, shape) = to_parry(p);
    let t = shape.cast_ray(&pose, &PRay::new(pv(origin), pv(dir)), t_max, true)?;
    if !matches!(p.shape, Shape::Cylinder { .. }) || t == 0.0 {
        return Some(t);
    }
    let inside = |t: f32| shape.contains_point(&pose, pv(origin + dir * t));
    let mut prev = (t - 5e-3).max(0.0);
    if inside(prev) {
        return Some(t);
    }
    for k in 1..=40 {
        let s = (t - 5e-3 + k as f32 * 2.5e-4).max(0.0);
        if inside(s) {
            let (mut lo, mut hi) = (prev, s);
            for _ in 0..40 {
                let mid = 0.5 * (lo + hi);
                if inside(mid) { hi = mid } else { lo = mid }
            }
            return (hi <= t_max).then_some(hi);
        }
        prev = s;
    }
    Some(t)
}

/// Whether parry says the point is inside (or on) the primitive.
pub fn parry_contains(p: &Primitive, x: Vec3) -> bool {
    let (pose, shape) = to_parry(p);
    shape.contains_point(&pose, pv(x))
}

/// The shape grown (`delta > 0`) or shrunk by `delta` in every dimension; the grown shape holds
/// the true shape's `delta`-neighbourhood, the shrunk one lies inside its `delta`-erosion.
pub fn inflate(s: Shape, delta: f32) -> Shape {
    match s {
        Shape::Cuboid { half } => {
            Shape::Cuboid { half: (half + Vec3::splat(delta)).max(Vec3::splat(1e-6)) }
        }
        Shape::Cylinder { radius, half_height } => Shape::Cylinder {
            radius: (radius + delta).max(1e-6),
            half_height: (half_height + delta).max(1e-6),
        },
        Shape::Capsule { radius, half_length } => {
            Shape::Capsule { radius: (radius + delta).max(1e-6), half_length }
        }
        Shape::Sphere { radius } => Shape::Sphere { radius: (radius + delta).max(1e-6) },
    }
}

pub fn prim(shape: Shape, pose: Pose, tag: Tag) -> Primitive {
    Primitive { pose, shape, tag }
}
