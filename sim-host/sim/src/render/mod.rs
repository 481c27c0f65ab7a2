//! Pictures of episodes: a top-down view (room, obstacles, the cylinder's track, the robot's
//! footprint and links, the base and end-effector tracks, the goal) with the depth image the
//! student saw next to it. Written as PNG by `ramm run --picture`.

pub mod canvas;
pub mod chart;

use crate::env::nav::NavTask;
use crate::geometry::{Primitive, Shape, Tag, Vec3};
use canvas::{Canvas, Rgb, depth_colour};
use ramm_core::obs::{DEPTH_H, DEPTH_MAX, DEPTH_MIN, DEPTH_W};

const BG: Rgb = [250, 250, 247];
const WALL: Rgb = [60, 60, 60];
const OBSTACLE: Rgb = [150, 150, 160];
const CYLINDER: Rgb = [220, 70, 50];
const CYL_TRACK: Rgb = [240, 170, 160];
const ROBOT: Rgb = [40, 110, 200];
const ROBOT_LINK: Rgb = [20, 60, 140];
const BASE_TRACK: Rgb = [130, 170, 230];
const EE_TRACK: Rgb = [40, 160, 90];
const GOAL: Rgb = [0, 150, 60];

/// What happened in one episode, recorded step by step for drawing.
#[derive(Clone, Debug, Default)]
pub struct EpisodeTrace {
    /// Base xy per step.
    pub base: Vec<(f32, f32)>,
    /// End-effector xy per step.
    pub ee: Vec<(f32, f32)>,
    /// Cylinder xy per step.
    pub cylinder: Vec<(f32, f32)>,
}

impl EpisodeTrace {
    /// Records the current state of `task`.
    pub fn record(&mut self, task: &NavTask) {
        let b = task.robot().base.planar();
        self.base.push((b.x, b.y));
        let e = task.ee_world();
        self.ee.push((e.x, e.y));
        if let Some(c) = task.scene().cylinder {
            self.cylinder.push((c.pos.x, c.pos.y));
        }
    }
}

/// Maps world xy (metres) to pixels.
struct View {
    scale: f32,
    half: f32,
}

impl View {
    fn px(&self, x: f32, y: f32) -> (f32, f32) {
        ((x + self.half) * self.scale, (self.half - y) * self.scale)
    }
}

fn hull(mut pts: Vec<(f32, f32)>) -> Vec<(f32, f32)> {
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let cross = |o: (f32, f32), a: (f32, f32), b: (f32, f32)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut lower: Vec<(f32, f32)> = Vec::new();
    for &p in &pts {
        while lower.len() >= 2 && cross(lower[lower.len() - 2], lower[lower.len() - 1], p) <= 0.0 {
            lower.pop();
        }
        lower.push(p);
    }
    let mut upper: Vec<(f32, f32)> = Vec::new();
    for &p in pts.iter().rev() {
        while upper.len() >= 2 && cross(upper[upper.len() - 2], upper[upper.len() - 1], p) <= 0.0 {
            upper.pop();
        }
        upper.push(p);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

fn draw_prim(c: &mut Canvas, v: &View, p: &Primitive, col: Rgb) {
    let to = |q: Vec3| v.px(q.x, q.y);
    match p.shape {
        Shape::Cuboid { half } => {
            let mut pts = Vec::with_capacity(8);
            for sx in [-1.0, 1.0] {
                for sy in [-1.0, 1.0] {
                    for sz in [-1.0, 1.0] {
                        pts.push(to(p.pose.transform_point(half * Vec3::new(sx, sy, sz))));
                    }
                }
            }
            c.polygon(&hull(pts), col);
        }
        Shape::Sphere { radius } => {
            let (x, y) = to(p.pose.translation);
            c.disc(x, y, radius * v.scale, col);
        }
        Shape::Capsule { radius, half_length }
        | Shape::Cylinder { radius, half_height: half_length } => {
            let a = to(p.pose.transform_point(Vec3::new(0.0, 0.0, -half_length)));
            let b = to(p.pose.transform_point(Vec3::new(0.0, 0.0, half_length)));
            c.line(a, b, 2.0 * radius * v.scale, col);
            c.disc(a.0, a.1, radius * v.scale, col);
            c.disc(b.0, b.1, radius * v.scale, col);
        }
    }
}

fn polyline(c: &mut Canvas, v: &View, pts: &[(f32, f32)], w: f32, col: Rgb) {
    for s in pts.windows(2) {
        c.line(v.px(s[0].0, s[0].1), v.px(s[1].0, s[1].1), w, col);
    }
}

/// The depth image as colours, each pixel a `k × k` block.
pub fn depth_canvas(depth: &[f32], k: usize) -> Canvas {
    let mut c = Canvas::new(DEPTH_W * k, DEPTH_H * k, BG);
    for (i, &d) in depth.iter().enumerate().take(DEPTH_W * DEPTH_H) {
        let (row, col) = (i / DEPTH_W, i % DEPTH_W);
        let rgb = depth_colour(d, DEPTH_MIN, DEPTH_MAX.min(6.0));
        for y in 0..k {
            for x in 0..k {
                c.put((col * k + x) as i64, (row * k + y) as i64, rgb);
            }
        }
    }
    c
}

/// Draws a navigation episode: the top-down view (`px` pixels per metre) with `depth` (87×58)
/// beside it.
pub fn nav_picture(task: &NavTask, trace: &EpisodeTrace, depth: &[f32], px: f32) -> Canvas {
    let side = task.scene().side + 0.4;
    let v = View { scale: px, half: side / 2.0 };
    let size = (side * px).ceil() as usize;
    let mut top = Canvas::new(size, size, BG);
    for p in &task.scene().statics {
        draw_prim(&mut top, &v, p, if p.tag == Tag::Wall { WALL } else { OBSTACLE });
    }
    polyline(&mut top, &v, &trace.cylinder, 3.0, CYL_TRACK);
    if let Some(p) = task.scene().cylinder_primitive() {
        draw_prim(&mut top, &v, &p, CYLINDER);
    }
    polyline(&mut top, &v, &trace.base, 3.0, BASE_TRACK);
    let prims = task.robot_primitives();
    if let Some(base) = prims.first() {
        draw_prim(&mut top, &v, base, ROBOT);
    }
    for p in prims.iter().skip(1) {
        draw_prim(&mut top, &v, p, ROBOT_LINK);
    }
    polyline(&mut top, &v, &trace.ee, 2.0, EE_TRACK);
    let g = task.goal();
    let (gx, gy) = v.px(g.x, g.y);
    let r = 0.15 * px;
    top.line((gx - r, gy - r), (gx + r, gy + r), 3.0, GOAL);
    top.line((gx - r, gy + r), (gx + r, gy - r), 3.0, GOAL);
    let k = ((size as f32 * 0.5) / DEPTH_H as f32).floor().max(2.0) as usize;
    let dimg = depth_canvas(depth, k);
    let mut out = Canvas::new(size + dimg.w + 20, size.max(dimg.h), BG);
    out.blit(&top, 0, 0);
    out.blit(&dimg, size + 10, (size - dimg.h.min(size)) / 2);
    out
}
