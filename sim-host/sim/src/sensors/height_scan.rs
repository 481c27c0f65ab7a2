//! The teacher's height scan: an 11×11 grid of vertical rays ahead of the base.
//!
//! Follows the authors' IsaacLab `RayCaster` (`sim-host/assets/hsr/hsr_facts.yaml`,
//! `teacher_height_scan`): a `SCAN_SIDE × SCAN_SIDE` grid with `SCAN_SPACING` between rays,
//! centred `SCAN_AHEAD` ahead of the base, yaw-aligned (the grid turns with the base's heading,
//! not with its pitch or roll), rays cast straight down from `SCAN_HEIGHT` = 20 m above the base.
//!
//! **Ordering** (IsaacLab `GridPatternCfg(ordering = "xy")`): `out[iy * SCAN_SIDE + ix]`, x (the
//! base's forward axis) in the inner loop; the ray sits at `(SCAN_AHEAD + (ix − 5)·SCAN_SPACING,
//! (iy − 5)·SCAN_SPACING)` in the yaw-aligned base frame (y to the left).
//!
//! **Value** (IsaacLab `mdp.height_scan`): `base_z − hit_z − offset`, `offset` = 0.5 by default.
//! The HSR's base frame sits on the floor (`base_z` = 0), so the flat floor reads **−0.5** and the
//! top of an obstacle of height `h` reads **−0.5 − h**: higher surfaces are more negative. We keep
//! IsaacLab's formula and offset (so the teacher's inputs match the authors' scale) rather than
//! re-centring on 0; set `offset = 0.0` to read the floor as 0 and an obstacle as `−h`. A ray that
//! hits nothing (possible only when the filter drops the floor) reads the floor height `z = 0`.
//!
//! **What it sees.** The default filter drops [`Tag::MovingCylinder`] and [`Tag::Robot`]: the
//! authors' scan was cast against the ground mesh only (IsaacLab's `RayCaster` takes one static
//! mesh), and the paper gives the teacher the cylinder as a separate masked observation. Walls,
//! obstacles, table and cube are seen (they are the static geometry of our procedural rooms).

use ramm_core::obs::{SCAN_AHEAD, SCAN_LEN, SCAN_SIDE, SCAN_SPACING};

use crate::geometry::{Aabb, Pose, Scene, Tag, TagSet, Vec3, cast_floor};

/// Height above the base from which the rays are cast, metres (IsaacLab offset z = 20).
pub const SCAN_HEIGHT: f32 = 20.0;
/// IsaacLab `mdp.height_scan`'s default offset, metres.
pub const SCAN_OFFSET: f32 = 0.5;

/// The height scanner: tag filter, offset and scratch (allocation-free after the first scan).
#[derive(Clone, Debug)]
pub struct HeightScanner {
    /// Which primitives the rays can hit (default: all but the moving cylinder and the robot).
    pub tags: TagSet,
    /// Subtracted from `base_z − hit_z` (default [`SCAN_OFFSET`]).
    pub offset: f32,
    /// How far ahead of the base the grid's centre sits, metres (default [`SCAN_AHEAD`], the
    /// authors' 0.8: the grid spans 0 to 1.6 m ahead; 0 centres it on the base).
    pub ahead: f32,
    cand: Vec<u32>,
}

impl Default for HeightScanner {
    fn default() -> Self {
        HeightScanner::new(
            TagSet::ALL.without(Tag::MovingCylinder).without(Tag::Robot),
            SCAN_OFFSET,
        )
    }
}

impl HeightScanner {
    /// A scanner with the given filter and offset.
    pub fn new(tags: TagSet, offset: f32) -> Self {
        HeightScanner { tags, offset, ahead: SCAN_AHEAD, cand: Vec::new() }
    }

    /// The same scanner with its grid centred `ahead` metres ahead of the base.
    pub fn with_ahead(self, ahead: f32) -> Self {
        HeightScanner { ahead, ..self }
    }

    /// The world-frame ray origins, in output order, for a base at `base` and the authors' grid
    /// position ([`SCAN_AHEAD`]).
    pub fn ray_origins(base: &Pose, out: &mut [Vec3; SCAN_LEN]) {
        Self::ray_origins_ahead(base, SCAN_AHEAD, out);
    }

    /// The world-frame ray origins, in output order, for a base at `base` and a grid centred
    /// `ahead` metres ahead of it.
    pub fn ray_origins_ahead(base: &Pose, ahead: f32, out: &mut [Vec3; SCAN_LEN]) {
        // Yaw only: the heading of the base's x axis (IsaacLab's yaw_quat), without trigonometry.
        let f = base.rotation * Vec3::X;
        let norm = (f.x * f.x + f.y * f.y).sqrt();
        let (c, s) = if norm > 0.0 { (f.x / norm, f.y / norm) } else { (1.0, 0.0) };
        let half = (SCAN_SIDE / 2) as f32;
        let z = base.translation.z + SCAN_HEIGHT;
        for iy in 0..SCAN_SIDE {
            let ly = (iy as f32 - half) * SCAN_SPACING;
            for ix in 0..SCAN_SIDE {
                let lx = ahead + (ix as f32 - half) * SCAN_SPACING;
                out[iy * SCAN_SIDE + ix] = Vec3::new(
                    base.translation.x + c * lx - s * ly,
                    base.translation.y + s * lx + c * ly,
                    z,
                );
            }
        }
    }

    /// Scans `scene` for a base at `base` into `out` (primitives culled by their xy AABB first;
    /// bit-identical to [`HeightScanner::scan_naive`]).
    pub fn scan(&mut self, scene: &Scene, base: &Pose, out: &mut [f32; SCAN_LEN]) {
        let mut origins = [Vec3::ZERO; SCAN_LEN];
        Self::ray_origins_ahead(base, self.ahead, &mut origins);
        let grid = origins.iter().fold(Aabb { min: origins[0], max: origins[0] }, |b, &p| {
            b.union(&Aabb { min: p, max: p })
        });
        self.cand.clear();
        for (i, p) in scene.prims.iter().enumerate() {
            let bb = p.aabb();
            if self.tags.contains(p.tag)
                && bb.min.x <= grid.max.x
                && bb.max.x >= grid.min.x
                && bb.min.y <= grid.max.y
                && bb.max.y >= grid.min.y
            {
                self.cand.push(i as u32);
            }
        }
        let floor = self.tags.contains(Tag::Floor);
        for (v, &o) in out.iter_mut().zip(&origins) {
            let mut best = f32::INFINITY;
            if floor && let Some(t) = cast_floor(o, -Vec3::Z, best) {
                best = t;
            }
            for &i in &self.cand {
                let p = &scene.prims[i as usize];
                if let Some(t) = p.cast_ray(o, -Vec3::Z, best) {
                    best = t;
                }
            }
            *v = self.value(base, o, best);
        }
    }

    /// [`HeightScanner::scan`] through [`Scene::cast_ray_filtered`], no culling (the reference).
    pub fn scan_naive(&self, scene: &Scene, base: &Pose, out: &mut [f32; SCAN_LEN]) {
        let mut origins = [Vec3::ZERO; SCAN_LEN];
        Self::ray_origins_ahead(base, self.ahead, &mut origins);
        for (v, &o) in out.iter_mut().zip(&origins) {
            let t = scene
                .cast_ray_filtered(o, -Vec3::Z, f32::INFINITY, self.tags)
                .map_or(f32::INFINITY, |h| h.t);
            *v = self.value(base, o, t);
        }
    }

    fn value(&self, base: &Pose, origin: Vec3, t: f32) -> f32 {
        let hit_z = if t.is_finite() { origin.z - t } else { 0.0 };
        base.translation.z - hit_z - self.offset
    }
}
