//! The mobile base: a holonomic, kinematic model that integrates a commanded body twist.
//!
//! The real base is an omnidirectional twin-caster drive (`hsr_facts.yaml: base.kinematic_model`);
//! for the RL simulator the commanded body twist `(vx, vy, wz)` is integrated directly
//! (docs/reference/simulation.md §4). Each substep the twist moves toward the command by at most
//! `base_accel · dt` per component, clamped to `±base_scale`, both from
//! [`ramm_core::action::HSR`] so the simulator and the action post-processing agree; the pose
//! then follows the new twist exactly (the SE(2) exponential, so a constant twist traces an exact
//! straight line or circle up to f32 rounding).

use core::f32::consts::{PI, TAU};

use glam::Vec3;
use ramm_core::action::{ActionLimits, HSR};
use ramm_core::obs::BASE_ACTIONS;

use crate::geometry::Pose;

/// A planar pose: position on the floor and heading.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Planar {
    /// x (m).
    pub x: f32,
    /// y (m).
    pub y: f32,
    /// Heading about z (rad), in `[−π, π)`.
    pub yaw: f32,
}

impl Planar {
    /// At `(x, y)` heading `yaw` (wrapped).
    pub fn new(x: f32, y: f32, yaw: f32) -> Self {
        Self { x, y, yaw: wrap_angle(yaw) }
    }

    /// The 3-D pose of base_link (on the floor, z = 0).
    pub fn pose(&self) -> Pose {
        Pose::from_xyz_yaw(Vec3::new(self.x, self.y, 0.0), self.yaw)
    }

    /// `other` expressed in this frame.
    pub fn relative(&self, other: &Planar) -> Planar {
        let (s, c) = self.yaw.sin_cos();
        let (dx, dy) = (other.x - self.x, other.y - self.y);
        Planar { x: c * dx + s * dy, y: -s * dx + c * dy, yaw: wrap_angle(other.yaw - self.yaw) }
    }
}

/// `a` wrapped into `[−π, π)`.
pub fn wrap_angle(a: f32) -> f32 {
    (a + PI).rem_euclid(TAU) - PI
}

/// The base's state and limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Base {
    pose: Planar,
    start: Planar,
    twist: [f32; BASE_ACTIONS],
    velocity: [f32; BASE_ACTIONS],
    accel: [f32; BASE_ACTIONS],
}

impl Default for Base {
    fn default() -> Self {
        Self::new()
    }
}

impl Base {
    /// At the world origin, at rest, with the HSR's limits.
    pub const fn new() -> Self {
        Self::with_limits(&HSR)
    }

    /// At the world origin, at rest, with the base limits of `limits`.
    pub const fn with_limits(limits: &ActionLimits) -> Self {
        let zero = Planar { x: 0.0, y: 0.0, yaw: 0.0 };
        Self {
            pose: zero,
            start: zero,
            twist: [0.0; BASE_ACTIONS],
            velocity: limits.base_scale,
            accel: limits.base_accel,
        }
    }

    /// Puts the base at `pose`, at rest, and makes `pose` the odometry origin (episode start).
    pub fn reset(&mut self, pose: Planar) {
        self.pose = Planar::new(pose.x, pose.y, pose.yaw);
        self.start = self.pose;
        self.twist = [0.0; BASE_ACTIONS];
    }

    /// One substep of `dt` seconds toward the commanded body twist `cmd = (vx, vy, wz)`
    /// (m/s, m/s, rad/s). A non-finite command component reads as 0.
    pub fn step(&mut self, cmd: &[f32; BASE_ACTIONS], dt: f32) {
        for (((v, &c), &vmax), &a) in
            self.twist.iter_mut().zip(cmd).zip(&self.velocity).zip(&self.accel)
        {
            let c = if c.is_finite() { c } else { 0.0 };
            let want = c.max(-vmax).min(vmax);
            let dv = a * dt;
            *v = want.max(*v - dv).min(*v + dv);
        }
        let [vx, vy, wz] = self.twist;
        // Body-frame displacement of a constant twist over dt: ∫ R(w t) v dt.
        let th = wz * dt;
        let (s, c) = th.sin_cos();
        let (a, b) = if th.abs() < 1e-4 {
            (dt * (1.0 - th * th / 6.0), dt * th * 0.5)
        } else {
            (s / wz, (1.0 - c) / wz)
        };
        let (dx, dy) = (a * vx - b * vy, b * vx + a * vy);
        let (sy, cy) = self.pose.yaw.sin_cos();
        self.pose.x += cy * dx - sy * dy;
        self.pose.y += sy * dx + cy * dy;
        self.pose.yaw = wrap_angle(self.pose.yaw + th);
    }

    /// The planar pose in the world.
    pub fn planar(&self) -> &Planar {
        &self.pose
    }

    /// base_link in the world.
    pub fn world_pose(&self) -> Pose {
        self.pose.pose()
    }

    /// The body twist `(vx, vy, wz)` now.
    pub fn twist(&self) -> &[f32; BASE_ACTIONS] {
        &self.twist
    }

    /// The odometry pose: the base in the episode's start frame (see [`Base::reset`]), as
    /// `[x, y, z, qw, qx, qy, qz]` (the layout of [`ramm_core::obs::RobotState::base_pose`]).
    pub fn odometry_pose(&self) -> [f32; 7] {
        let p = self.start.relative(&self.pose);
        let (s, c) = (0.5 * p.yaw).sin_cos();
        [p.x, p.y, 0.0, c, 0.0, 0.0, s]
    }

    /// The body twist as `[vx, vy, vz, wx, wy, wz]` in the base frame (the layout of
    /// [`ramm_core::obs::RobotState::base_vel`]).
    pub fn odometry_twist(&self) -> [f32; 6] {
        let [vx, vy, wz] = self.twist;
        [vx, vy, 0.0, 0.0, 0.0, wz]
    }
}
