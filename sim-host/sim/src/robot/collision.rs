//! The robot's collision primitives: link-frame shapes from [`hsr::COLLISION`], placed in the
//! world for a base pose and a joint configuration.
//!
//! Shapes follow [`crate::geometry::Shape`]'s conventions: capsules and cylinders along their
//! local z, centred at their local origin. A source capsule `a`–`b` becomes a [`Shape::Capsule`]
//! at the midpoint, its z turned onto `b − a`; an axis-aligned box becomes a [`Shape::Cuboid`]
//! at its centre.

use glam::{Quat, Vec3};

use super::hsr::{self, COLLISION_COUNT, ShapeSpec};
use super::kinematics::{Link, LinkPoses};
use crate::geometry::{Pose, Primitive, Shape, Tag};

/// A collision shape in its link's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkShape {
    /// Name, as in [`hsr::COLLISION`].
    pub name: &'static str,
    /// The link that carries it.
    pub link: Link,
    /// Where the shape's local frame sits in the link frame.
    pub local: Pose,
    /// The shape.
    pub shape: Shape,
}

impl LinkShape {
    /// The link-frame shape for a source description.
    pub fn from_spec(spec: &hsr::CollisionSpec) -> Self {
        let (local, shape) = match spec.shape {
            ShapeSpec::Capsule { a, b, r } => {
                let (a, b) = (Vec3::from_array(a), Vec3::from_array(b));
                let d = b - a;
                let rotation = Quat::from_rotation_arc(Vec3::Z, d.normalize_or(Vec3::Z));
                (
                    Pose::new(0.5 * (a + b), rotation),
                    Shape::Capsule { radius: r, half_length: 0.5 * d.length() },
                )
            }
            ShapeSpec::Sphere { c, r } => {
                (Pose::from_translation(Vec3::from_array(c)), Shape::Sphere { radius: r })
            }
            ShapeSpec::Cylinder { c, r, half_height } => (
                Pose::from_translation(Vec3::from_array(c)),
                Shape::Cylinder { radius: r, half_height },
            ),
            ShapeSpec::Aabb { min, max } => {
                let (lo, hi) = (Vec3::from_array(min), Vec3::from_array(max));
                (Pose::from_translation(0.5 * (lo + hi)), Shape::Cuboid { half: 0.5 * (hi - lo) })
            }
        };
        Self { name: spec.name, link: spec.link, local, shape }
    }
}

/// The HSR's collision body: every [`LinkShape`], ready to be placed.
#[derive(Clone, Debug)]
pub struct RobotBody {
    shapes: [LinkShape; COLLISION_COUNT],
}

impl Default for RobotBody {
    fn default() -> Self {
        Self::hsr()
    }
}

impl RobotBody {
    /// Number of primitives [`RobotBody::write_world`] writes.
    pub const COUNT: usize = COLLISION_COUNT;
    /// Index of the base cylinder, which stands on the floor (z 0–0.705 m) by design: floor
    /// contact checks skip it.
    pub const BASE: usize = 0;

    /// The HSR's shapes from [`hsr::COLLISION`].
    pub fn hsr() -> Self {
        Self { shapes: hsr::COLLISION.map(|s| LinkShape::from_spec(&s)) }
    }

    /// The link-frame shapes, in [`hsr::COLLISION`] order.
    pub fn shapes(&self) -> &[LinkShape; COLLISION_COUNT] {
        &self.shapes
    }

    /// The world-frame primitive of shape `i` (see [`RobotBody::shapes`]).
    #[inline]
    fn place(shape: &LinkShape, base: &Pose, links: &LinkPoses) -> Primitive {
        let pose = base.mul(&links.get(shape.link).mul(&shape.local));
        Primitive { pose, shape: shape.shape, tag: Tag::Robot }
    }

    /// Writes the world-frame primitives ([`Tag::Robot`]) for the base at `base` (base_link in
    /// the world) and link poses `links` (from [`super::kinematics::forward`]) into the first
    /// [`RobotBody::COUNT`] entries of `out`, in [`hsr::COLLISION`] order. Returns how many it
    /// wrote: `COUNT`, or `out.len()` when `out` is shorter.
    pub fn write_world(&self, base: &Pose, links: &LinkPoses, out: &mut [Primitive]) -> usize {
        let mut n = 0;
        for (dst, s) in out.iter_mut().zip(&self.shapes) {
            *dst = Self::place(s, base, links);
            n += 1;
        }
        n
    }

    /// Appends the world-frame primitives to `out` (no allocation once `out` has room for
    /// [`RobotBody::COUNT`] more; a scene typically truncates to its static part and appends
    /// these every substep).
    pub fn append_world(&self, base: &Pose, links: &LinkPoses, out: &mut Vec<Primitive>) {
        out.extend(self.shapes.iter().map(|s| Self::place(s, base, links)));
    }
}
