//! Geometry shared by the simulator's collision checks and sensors: rigid poses, the primitive
//! shapes scenes are made of, and scenes; analytic ray casts (`ray.rs`), overlap tests
//! (`overlap.rs`), bounds for culling (`bounds.rs`) and tag filters (`tags.rs`).
//!
//! Conventions: metres, z up, right-handed; a pose maps local coordinates to world (or parent)
//! coordinates: `p_world = rotation * p_local + translation`.

pub mod bounds;
pub mod overlap;
pub mod ray;
pub mod tags;

pub use bounds::Aabb;
pub use glam::{Quat, Vec3};
pub use overlap::{distance, overlaps, overlaps_floor, overlaps_narrow};
pub use ray::{Hit, cast_floor};
pub use tags::TagSet;

/// A rigid transform.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Translation.
    pub translation: Vec3,
    /// Rotation (unit quaternion).
    pub rotation: Quat,
}

impl Pose {
    /// The identity.
    pub const IDENTITY: Pose = Pose { translation: Vec3::ZERO, rotation: Quat::IDENTITY };

    /// A pose from a translation and a rotation.
    pub fn new(translation: Vec3, rotation: Quat) -> Self {
        Self { translation, rotation }
    }
    /// A pure translation.
    pub fn from_translation(t: Vec3) -> Self {
        Self { translation: t, rotation: Quat::IDENTITY }
    }
    /// A translation and a rotation about z by `yaw`.
    pub fn from_xyz_yaw(t: Vec3, yaw: f32) -> Self {
        Self { translation: t, rotation: Quat::from_rotation_z(yaw) }
    }
    /// `self ∘ other` (apply `other` first).
    pub fn mul(&self, other: &Pose) -> Pose {
        Pose {
            translation: self.rotation * other.translation + self.translation,
            rotation: (self.rotation * other.rotation).normalize(),
        }
    }
    /// The inverse transform.
    pub fn inverse(&self) -> Pose {
        let r = self.rotation.conjugate();
        Pose { translation: -(r * self.translation), rotation: r }
    }
    /// Maps a local point to the parent frame.
    pub fn transform_point(&self, p: Vec3) -> Vec3 {
        self.rotation * p + self.translation
    }
    /// Maps a local direction to the parent frame.
    pub fn transform_vector(&self, v: Vec3) -> Vec3 {
        self.rotation * v
    }
}

/// A primitive shape in its local frame (centred at the local origin).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// Box with half extents.
    Cuboid {
        /// Half extents along local x, y, z.
        half: Vec3,
    },
    /// Cylinder along local z.
    Cylinder {
        /// Radius.
        radius: f32,
        /// Half of the height.
        half_height: f32,
    },
    /// Capsule along local z: a segment from `-half_length` to `+half_length` swept by `radius`.
    Capsule {
        /// Radius.
        radius: f32,
        /// Half of the segment length (caps excluded).
        half_length: f32,
    },
    /// Sphere.
    Sphere {
        /// Radius.
        radius: f32,
    },
}

/// What a primitive is, for rewards, termination and rendering.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Tag {
    /// The floor plane z = 0 (never stored as a primitive; scenes have an implicit floor).
    Floor,
    /// Room wall.
    Wall,
    /// Static obstacle.
    Obstacle,
    /// The moving cylinder of the navigation task.
    MovingCylinder,
    /// The pick task's table.
    Table,
    /// The pick task's cube.
    Cube,
    /// A part of the robot itself.
    Robot,
}

/// A placed primitive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Primitive {
    /// Where it is.
    pub pose: Pose,
    /// What shape.
    pub shape: Shape,
    /// What it is.
    pub tag: Tag,
}

/// A scene: an implicit floor at z = 0 plus primitives, owned per env and rebuilt in place.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// The primitives (walls, obstacles, moving cylinder, table, cube, robot links).
    pub prims: Vec<Primitive>,
}
