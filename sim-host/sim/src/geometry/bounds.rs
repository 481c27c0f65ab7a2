//! Bounds for culling: axis-aligned boxes, bounding radii and support extents.
//!
//! The *support extent* of a centred shape along a direction `n` is `max_{p ∈ shape} n·p`; all
//! four shapes are symmetric about their origin, so the shape's projection onto `n` is
//! `[c·n − e, c·n + e]` for centre `c`. It is exact (not a bound), homogeneous in `n` (no need to
//! normalise) and is what the AABBs and the depth camera's tile culling are built from.

use glam::Mat3;

use super::{Primitive, Shape, Vec3};

/// An axis-aligned box in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Lower corner.
    pub min: Vec3,
    /// Upper corner.
    pub max: Vec3,
}

impl Aabb {
    /// The box `[centre − half, centre + half]`.
    pub fn from_centre_half(centre: Vec3, half: Vec3) -> Aabb {
        Aabb { min: centre - half, max: centre + half }
    }
    /// Whether the two closed boxes share a point (touching counts).
    pub fn overlaps(&self, other: &Aabb) -> bool {
        self.min.x <= other.max.x
            && other.min.x <= self.max.x
            && self.min.y <= other.max.y
            && other.min.y <= self.max.y
            && self.min.z <= other.max.z
            && other.min.z <= self.max.z
    }
    /// The box grown by `margin` on every side.
    #[must_use]
    pub fn inflated(&self, margin: f32) -> Aabb {
        Aabb { min: self.min - Vec3::splat(margin), max: self.max + Vec3::splat(margin) }
    }
    /// The smallest box holding both.
    #[must_use]
    pub fn union(&self, other: &Aabb) -> Aabb {
        Aabb { min: self.min.min(other.min), max: self.max.max(other.max) }
    }
}

impl Shape {
    /// `max_{p ∈ shape} n·p` for a direction `n` in the shape's local frame (exact; scales with
    /// `|n|`, so `n` need not be unit).
    pub fn support_extent(&self, n: Vec3) -> f32 {
        match *self {
            Shape::Cuboid { half } => n.x.abs() * half.x + n.y.abs() * half.y + n.z.abs() * half.z,
            Shape::Cylinder { radius, half_height } => {
                n.z.abs() * half_height + radius * (n.x * n.x + n.y * n.y).sqrt()
            }
            Shape::Capsule { radius, half_length } => n.z.abs() * half_length + radius * n.length(),
            Shape::Sphere { radius } => radius * n.length(),
        }
    }
    /// The radius of the smallest origin-centred sphere holding the shape.
    pub fn bounding_radius(&self) -> f32 {
        match *self {
            Shape::Cuboid { half } => half.length(),
            Shape::Cylinder { radius, half_height } => radius.hypot(half_height),
            Shape::Capsule { radius, half_length } => half_length + radius,
            Shape::Sphere { radius } => radius,
        }
    }
    /// The local-frame point of the shape farthest along `n` (a support point; ties broken toward
    /// the `+` side). Used by the GJK fallback of [`overlaps`](super::overlaps).
    pub fn support_point(&self, n: Vec3) -> Vec3 {
        let sgn = |v: f32| if v < 0.0 { -1.0 } else { 1.0 };
        match *self {
            Shape::Cuboid { half } => {
                Vec3::new(sgn(n.x) * half.x, sgn(n.y) * half.y, sgn(n.z) * half.z)
            }
            Shape::Cylinder { radius, half_height } => {
                let rho = (n.x * n.x + n.y * n.y).sqrt();
                let (x, y) =
                    if rho > 0.0 { (n.x / rho * radius, n.y / rho * radius) } else { (0.0, 0.0) };
                Vec3::new(x, y, sgn(n.z) * half_height)
            }
            Shape::Capsule { radius, half_length } => {
                let len = n.length();
                let round = if len > 0.0 { n * (radius / len) } else { Vec3::ZERO };
                Vec3::new(0.0, 0.0, sgn(n.z) * half_length) + round
            }
            Shape::Sphere { radius } => {
                let len = n.length();
                if len > 0.0 { n * (radius / len) } else { Vec3::ZERO }
            }
        }
    }
}

impl Primitive {
    /// The support extent along a world-frame direction (see the module docs).
    pub fn support_extent(&self, n_world: Vec3) -> f32 {
        self.shape.support_extent(self.pose.rotation.conjugate() * n_world)
    }
    /// The world-frame AABB; tight (each face touches the shape).
    pub fn aabb(&self) -> Aabb {
        // Row i of R is R^T e_i: the world axis e_i in local coordinates.
        let r = Mat3::from_quat(self.pose.rotation).transpose();
        let half = Vec3::new(
            self.shape.support_extent(r.x_axis),
            self.shape.support_extent(r.y_axis),
            self.shape.support_extent(r.z_axis),
        );
        Aabb::from_centre_half(self.pose.translation, half)
    }
    /// The world-frame bounding sphere `(centre, radius)`.
    pub fn bounding_sphere(&self) -> (Vec3, f32) {
        (self.pose.translation, self.shape.bounding_radius())
    }
}
