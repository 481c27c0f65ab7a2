//! Procedural navigation rooms and the moving cylinder.
//!
//! A room is a square of side `room_size` (uniform in the configured range) with four walls,
//! static obstacles (yawed boxes and upright cylinders of random size) placed uniformly but kept
//! clear of the robot's start and of the goal, and one cylinder (r 0.15 m) that walks randomly at
//! up to 0.5 m/s: its target velocity is redrawn every 1–3 s uniformly in the disc of the top
//! speed, it accelerates towards it at 1 m/s², and it turns back from walls and obstacles.
//!
//! Placement uses exact 2-D footprints (circles and yawed rectangles); everything is drawn from
//! the env's own [`Rng`], so a room is a function of `(seed, env, episode)`.

use super::config::NavConfig;
use super::rng::Rng;
use crate::geometry::{Pose, Primitive, Shape, Tag, Vec3};
use glam::Vec2;

/// Wall thickness and height (m).
const WALL: (f32, f32) = (0.1, 1.5);
/// Clearance kept between obstacles and the robot's start position (m, centre to footprint).
const START_CLEARANCE: f32 = 0.8;
/// Clearance kept between obstacles and the goal's xy (m).
const GOAL_CLEARANCE: f32 = 0.45;
/// Acceleration of the moving cylinder towards its target velocity (m/s²).
const CYLINDER_ACCEL: f32 = 1.0;

/// A 2-D footprint for placement and the cylinder's avoidance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Footprint {
    /// Circle.
    Circle {
        /// Centre.
        c: Vec2,
        /// Radius.
        r: f32,
    },
    /// Rectangle with half extents, rotated by `yaw`.
    Rect {
        /// Centre.
        c: Vec2,
        /// Half extents.
        half: Vec2,
        /// Rotation about z.
        yaw: f32,
    },
}

impl Footprint {
    /// Distance from `p` to the footprint (negative inside).
    pub fn signed_distance(&self, p: Vec2) -> f32 {
        match *self {
            Footprint::Circle { c, r } => (p - c).length() - r,
            Footprint::Rect { c, half, yaw } => {
                let d = Vec2::from_angle(-yaw).rotate(p - c);
                let q = d.abs() - half;
                q.max(Vec2::ZERO).length() + q.x.max(q.y).min(0.0)
            }
        }
    }
}

/// The moving cylinder's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MovingCylinder {
    /// Centre position (xy).
    pub pos: Vec2,
    /// Velocity (xy).
    pub vel: Vec2,
    /// Velocity it accelerates towards.
    pub target: Vec2,
    /// Seconds until the target is redrawn.
    pub retarget_in: f32,
}

/// One generated room.
#[derive(Clone, Debug, Default)]
pub struct NavScene {
    /// Room side (m); the room spans `[−side/2, side/2]²`.
    pub side: f32,
    /// Walls and static obstacles.
    pub statics: Vec<Primitive>,
    /// Footprints of the static obstacles (walls excluded; the room bounds handle them).
    pub footprints: Vec<Footprint>,
    /// The moving cylinder, if any.
    pub cylinder: Option<MovingCylinder>,
    /// Cylinder radius, height and centre height (from the config).
    pub cylinder_shape: (f32, f32, f32),
    /// Top speed of the cylinder.
    pub cylinder_speed: f32,
}

impl NavScene {
    /// Regenerates the room in place for an episode whose robot starts at `start` (xy) and whose
    /// goal is at `goal` (xy); allocations are reused.
    pub fn generate(&mut self, cfg: &NavConfig, rng: &mut Rng, start: Vec2, goal: Vec2) {
        self.statics.clear();
        self.footprints.clear();
        self.side = rng.range(cfg.room_size[0], cfg.room_size[1]);
        self.cylinder_shape = (cfg.cylinder_radius, cfg.cylinder_height, cfg.cylinder_z);
        self.cylinder_speed = cfg.cylinder_speed;
        let h = self.side / 2.0;
        for (c, half) in [
            (Vec2::new(h + WALL.0 / 2.0, 0.0), Vec2::new(WALL.0 / 2.0, h + WALL.0)),
            (Vec2::new(-h - WALL.0 / 2.0, 0.0), Vec2::new(WALL.0 / 2.0, h + WALL.0)),
            (Vec2::new(0.0, h + WALL.0 / 2.0), Vec2::new(h + WALL.0, WALL.0 / 2.0)),
            (Vec2::new(0.0, -h - WALL.0 / 2.0), Vec2::new(h + WALL.0, WALL.0 / 2.0)),
        ] {
            self.statics.push(Primitive {
                pose: Pose::from_translation(Vec3::new(c.x, c.y, WALL.1 / 2.0)),
                shape: Shape::Cuboid { half: Vec3::new(half.x, half.y, WALL.1 / 2.0) },
                tag: Tag::Wall,
            });
        }
        let n = cfg.obstacles[0] + rng.below(cfg.obstacles[1] - cfg.obstacles[0] + 1);
        let mut placed = 0;
        for _attempt in 0..(n * 20) {
            if placed == n {
                break;
            }
            let is_box = rng.uniform() < 0.5;
            let c = Vec2::new(rng.symmetric(h - 0.3), rng.symmetric(h - 0.3));
            let (fp, prim) = if is_box {
                let half = Vec2::new(rng.range(0.1, 0.4), rng.range(0.1, 0.4));
                let hz = rng.range(0.15, 0.6);
                let yaw = rng.range(-std::f32::consts::PI, std::f32::consts::PI);
                (
                    Footprint::Rect { c, half, yaw },
                    Primitive {
                        pose: Pose::from_xyz_yaw(Vec3::new(c.x, c.y, hz), yaw),
                        shape: Shape::Cuboid { half: Vec3::new(half.x, half.y, hz) },
                        tag: Tag::Obstacle,
                    },
                )
            } else {
                let r = rng.range(0.1, 0.3);
                let hz = rng.range(0.25, 0.6);
                (
                    Footprint::Circle { c, r },
                    Primitive {
                        pose: Pose::from_translation(Vec3::new(c.x, c.y, hz)),
                        shape: Shape::Cylinder { radius: r, half_height: hz },
                        tag: Tag::Obstacle,
                    },
                )
            };
            if fp.signed_distance(start) < START_CLEARANCE
                || fp.signed_distance(goal) < GOAL_CLEARANCE
            {
                continue;
            }
            self.footprints.push(fp);
            self.statics.push(prim);
            placed += 1;
        }
        // The moving cylinder starts ≥ 1.2 m from the robot, clear of obstacles.
        self.cylinder = None;
        let r = cfg.cylinder_radius;
        for _attempt in 0..50 {
            let p = Vec2::new(rng.symmetric(h - r - 0.05), rng.symmetric(h - r - 0.05));
            if (p - start).length() < 1.2 || !self.clear(p, r + 0.05) {
                continue;
            }
            let mut cyl =
                MovingCylinder { pos: p, vel: Vec2::ZERO, target: Vec2::ZERO, retarget_in: 0.0 };
            Self::retarget(&mut cyl, self.cylinder_speed, rng);
            self.cylinder = Some(cyl);
            break;
        }
    }

    /// Whether a disc of radius `r` at `p` is inside the room and clear of every obstacle.
    pub fn clear(&self, p: Vec2, r: f32) -> bool {
        let h = self.side / 2.0;
        p.x.abs() <= h - r
            && p.y.abs() <= h - r
            && self.footprints.iter().all(|f| f.signed_distance(p) >= r)
    }

    fn retarget(c: &mut MovingCylinder, speed: f32, rng: &mut Rng) {
        // Uniform in the disc of radius `speed`.
        let rho = speed * rng.uniform().sqrt();
        let phi = rng.range(-std::f32::consts::PI, std::f32::consts::PI);
        c.target = Vec2::from_angle(phi) * rho;
        c.retarget_in = rng.range(1.0, 3.0);
    }

    /// Advances the moving cylinder by `dt` seconds.
    pub fn step_cylinder(&mut self, dt: f32, rng: &mut Rng) {
        let Some(mut c) = self.cylinder else { return };
        c.retarget_in -= dt;
        if c.retarget_in <= 0.0 {
            Self::retarget(&mut c, self.cylinder_speed, rng);
        }
        let dv = c.target - c.vel;
        let max = CYLINDER_ACCEL * dt;
        c.vel += if dv.length() > max { dv.normalize() * max } else { dv };
        c.vel = c.vel.clamp_length_max(self.cylinder_speed);
        let next = c.pos + c.vel * dt;
        let r = self.cylinder_shape.0;
        if self.clear(next, r) {
            c.pos = next;
        } else {
            // Turn back: reverse and pick a new direction away from the obstacle.
            c.vel = -c.vel;
            c.target = -c.target;
            c.retarget_in = rng.range(1.0, 3.0);
        }
        self.cylinder = Some(c);
    }

    /// The moving cylinder as a primitive.
    pub fn cylinder_primitive(&self) -> Option<Primitive> {
        let (r, height, z) = self.cylinder_shape;
        self.cylinder.map(|c| Primitive {
            pose: Pose::from_translation(Vec3::new(c.pos.x, c.pos.y, z)),
            shape: Shape::Cylinder { radius: r, half_height: height / 2.0 },
            tag: Tag::MovingCylinder,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rooms_keep_start_and_goal_clear_and_are_reproducible() {
        let cfg = NavConfig::default();
        for ep in 0..50 {
            let (start, goal) = (Vec2::ZERO, Vec2::new(1.5, -0.7));
            let mut a = NavScene::default();
            a.generate(&cfg, &mut Rng::for_episode(3, 1, ep), start, goal);
            let mut b = NavScene::default();
            b.generate(&cfg, &mut Rng::for_episode(3, 1, ep), start, goal);
            assert_eq!(a.statics, b.statics);
            assert!(a.side >= 5.0 && a.side <= 8.0);
            assert!(a.footprints.iter().all(|f| f.signed_distance(start) >= START_CLEARANCE));
            assert!(a.footprints.iter().all(|f| f.signed_distance(goal) >= GOAL_CLEARANCE));
            assert_eq!(a.statics.iter().filter(|p| p.tag == Tag::Wall).count(), 4);
            let c = a.cylinder.expect("a cylinder fits in every default room");
            assert!((c.pos - start).length() >= 1.2);
        }
    }

    #[test]
    fn the_cylinder_stays_in_bounds_below_top_speed() {
        let cfg = NavConfig::default();
        let mut s = NavScene::default();
        let mut rng = Rng::for_episode(9, 0, 0);
        s.generate(&cfg, &mut rng, Vec2::ZERO, Vec2::new(1.0, 1.0));
        let mut moved = 0.0;
        let mut last = s.cylinder.unwrap().pos;
        for _ in 0..120 * 60 {
            s.step_cylinder(1.0 / 120.0, &mut rng);
            let c = s.cylinder.unwrap();
            assert!(c.vel.length() <= cfg.cylinder_speed + 1e-5);
            assert!(s.clear(c.pos, cfg.cylinder_radius), "cylinder at {:?} left free space", c.pos);
            moved += (c.pos - last).length();
            last = c.pos;
        }
        assert!(moved > 5.0, "the cylinder walks (moved {moved} m in 60 s)");
    }

    #[test]
    fn rect_signed_distance() {
        let f = Footprint::Rect {
            c: Vec2::new(1.0, 0.0),
            half: Vec2::new(0.5, 0.2),
            yaw: std::f32::consts::FRAC_PI_2,
        };
        // Rotated 90°: extends ±0.2 in x and ±0.5 in y around (1, 0).
        assert!((f.signed_distance(Vec2::new(1.0, 1.0)) - 0.5).abs() < 1e-5);
        assert!((f.signed_distance(Vec2::new(1.5, 0.0)) - 0.3).abs() < 1e-5);
        assert!(f.signed_distance(Vec2::new(1.0, 0.0)) < 0.0);
    }
}
