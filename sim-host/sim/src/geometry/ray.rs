//! Analytic ray casts against the four shapes and the implicit floor.
//!
//! **Convention (front faces only).** A ray `origin + t·dir`, `t ≥ 0`, hits a primitive where it
//! *enters* it. A ray that starts inside a primitive does not hit that primitive (like back-face
//! culling in a rasteriser): a camera inside the head's collision capsule sees out of it, and a
//! height-scan ray never reports the shape it starts in. The floor is the solid half-space
//! `z ≤ 0`: rays from above that point down hit it; rays from below never do. An origin exactly on
//! a surface may go either way under rounding; keep sensors off surfaces.
//!
//! Each convex shape is intersected with the ray's line as an interval `[t_enter, t_exit]`:
//! the cuboid by the slab test in its local frame (any rotation), the cylinder as an infinite
//! cylinder (numerically stable quadratic) cut by the cap slab, the sphere by the same quadratic,
//! the capsule as the union of its cylinder and its two end spheres (a convex union, so one
//! interval). A hit is `t_enter` when `0 ≤ t_enter ≤ t_exit` and `t_enter ≤ t_max`.
//! The returned `t` does not depend on `t_max` (it only filters), so nearest-hit searches give
//! the same bits whatever order, culling or `t_max` shrinking they use.

use super::{Primitive, Scene, Shape, Tag, TagSet, Vec3};

/// The nearest hit of a scene ray cast.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit; the distance along the ray for a unit `dir`.
    pub t: f32,
    /// What was hit ([`Tag::Floor`] for the implicit floor).
    pub tag: Tag,
}

/// Clips `[lo, hi]` by the slab `|o + t·d| ≤ h`; false when the result is empty.
#[inline(always)]
fn clip_slab(o: f32, d: f32, h: f32, lo: &mut f32, hi: &mut f32) -> bool {
    if d.abs() < f32::MIN_POSITIVE {
        // Parallel to the slab (and no 0·∞ below): inside it for every t, or never.
        return o.abs() <= h;
    }
    let inv = 1.0 / d;
    let a = (-h - o) * inv;
    let b = (h - o) * inv;
    let (t0, t1) = if a <= b { (a, b) } else { (b, a) };
    *lo = lo.max(t0);
    *hi = hi.min(t1);
    *lo <= *hi
}

/// Roots of `a t² + 2 b t + c = 0` (`a > 0`), ordered, by the cancellation-free formula.
#[inline(always)]
fn quadratic_interval(a: f32, b: f32, c: f32) -> Option<(f32, f32)> {
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    let sq = disc.sqrt();
    let q = if b >= 0.0 { -(b + sq) } else { sq - b };
    if q == 0.0 {
        // b = 0 and disc = 0: a tangent line through the origin's closest point.
        return Some((0.0, 0.0));
    }
    let (r0, r1) = (q / a, c / q);
    Some(if r0 <= r1 { (r0, r1) } else { (r1, r0) })
}

#[inline(always)]
fn sphere_interval(o: Vec3, d: Vec3, radius: f32) -> Option<(f32, f32)> {
    let a = d.dot(d);
    quadratic_interval(a, o.dot(d), o.dot(o) - radius * radius)
}

#[inline(always)]
fn cylinder_interval(o: Vec3, d: Vec3, radius: f32, half_height: f32) -> Option<(f32, f32)> {
    let (mut lo, mut hi) = (f32::NEG_INFINITY, f32::INFINITY);
    if !clip_slab(o.z, d.z, half_height, &mut lo, &mut hi) {
        return None;
    }
    let a = d.x * d.x + d.y * d.y;
    let c = o.x * o.x + o.y * o.y - radius * radius;
    if a < f32::MIN_POSITIVE {
        // Parallel to the axis: inside the infinite cylinder for every t, or never.
        return (c <= 0.0).then_some((lo, hi));
    }
    let (s0, s1) = quadratic_interval(a, o.x * d.x + o.y * d.y, c)?;
    let (lo, hi) = (lo.max(s0), hi.min(s1));
    (lo <= hi).then_some((lo, hi))
}

impl Shape {
    /// The interval of `t` over which the line `o + t·d` (local frame; `d ≠ 0`) is inside the
    /// closed shape, or `None` when it misses.
    pub fn ray_interval(&self, o: Vec3, d: Vec3) -> Option<(f32, f32)> {
        match *self {
            Shape::Cuboid { half } => {
                let (mut lo, mut hi) = (f32::NEG_INFINITY, f32::INFINITY);
                let inside = clip_slab(o.x, d.x, half.x, &mut lo, &mut hi)
                    && clip_slab(o.y, d.y, half.y, &mut lo, &mut hi)
                    && clip_slab(o.z, d.z, half.z, &mut lo, &mut hi);
                inside.then_some((lo, hi))
            }
            Shape::Cylinder { radius, half_height } => cylinder_interval(o, d, radius, half_height),
            Shape::Sphere { radius } => sphere_interval(o, d, radius),
            Shape::Capsule { radius, half_length } => {
                let axis = Vec3::new(0.0, 0.0, half_length);
                let mut acc: Option<(f32, f32)> = None;
                let mut join = |iv: Option<(f32, f32)>| {
                    if let Some((a, b)) = iv {
                        acc = Some(match acc {
                            Some((lo, hi)) => (lo.min(a), hi.max(b)),
                            None => (a, b),
                        });
                    }
                };
                if half_length > 0.0 {
                    join(cylinder_interval(o, d, radius, half_length));
                }
                join(sphere_interval(o - axis, d, radius));
                join(sphere_interval(o + axis, d, radius));
                acc
            }
        }
    }

    /// Front-face ray cast in the local frame: the entry parameter `t ∈ [0, t_max]`, or `None`
    /// (missed, entry beyond `t_max`, or the origin is inside). See the module docs.
    #[inline]
    pub fn cast_local_ray(&self, o: Vec3, d: Vec3, t_max: f32) -> Option<f32> {
        let (t_enter, _) = self.ray_interval(o, d)?;
        (t_enter >= 0.0 && t_enter <= t_max).then_some(t_enter)
    }
}

impl Primitive {
    /// Front-face ray cast in the world frame (`dir` unit, so `t` is a distance); see the module
    /// docs.
    #[inline]
    pub fn cast_ray(&self, origin: Vec3, dir: Vec3, t_max: f32) -> Option<f32> {
        let inv = self.pose.rotation.conjugate();
        self.shape.cast_local_ray(inv * (origin - self.pose.translation), inv * dir, t_max)
    }
}

/// Ray cast against the implicit floor, the solid half-space `z ≤ 0`: hits only from above
/// (`origin.z ≥ 0`, `dir.z < 0`), at `t = origin.z / −dir.z ≤ t_max`.
#[inline]
pub fn cast_floor(origin: Vec3, dir: Vec3, t_max: f32) -> Option<f32> {
    if origin.z < 0.0 || dir.z >= 0.0 {
        return None;
    }
    let t = origin.z / -dir.z;
    (t <= t_max).then_some(t)
}

impl Scene {
    /// The nearest front-face hit along `origin + t·dir`, `t ∈ [0, t_max]` (`dir` unit), over the
    /// floor and every primitive. Ties go to the floor, then to the lower primitive index.
    pub fn cast_ray(&self, origin: Vec3, dir: Vec3, t_max: f32) -> Option<Hit> {
        self.cast_ray_filtered(origin, dir, t_max, TagSet::ALL)
    }

    /// [`Scene::cast_ray`] restricted to primitives (and the floor) whose tag is in `tags`.
    pub fn cast_ray_filtered(
        &self,
        origin: Vec3,
        dir: Vec3,
        t_max: f32,
        tags: TagSet,
    ) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut limit = t_max;
        if tags.contains(Tag::Floor)
            && let Some(t) = cast_floor(origin, dir, limit)
        {
            best = Some(Hit { t, tag: Tag::Floor });
            limit = t;
        }
        for p in &self.prims {
            if !tags.contains(p.tag) {
                continue;
            }
            if let Some(t) = p.cast_ray(origin, dir, limit)
                && best.is_none_or(|b| t < b.t)
            {
                best = Some(Hit { t, tag: p.tag });
                limit = t;
            }
        }
        best
    }
}
