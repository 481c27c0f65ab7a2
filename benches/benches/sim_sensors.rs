//! The simulator's sensors: 87×58 depth images per second (tile-culled at 8/12/16 px against the
//! unculled reference) and 11×11 height scans per second (AABB-culled against the scene-wide
//! cast), on a 20-primitive room: 4 walls, 8 yawed boxes, 8 vertical cylinders, plus the floor.
//! The camera is the HSR head of `sim-host/assets/hsr/hsr_facts.yaml` (0.978 m up, 30° down), cycled over
//! 64 base poses. Throughput: one image (scan) per element.
//!
//! `cargo bench -p ramm-benches --bench sim_sensors`

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use ramm_core::obs::{DEPTH_LEN, SCAN_LEN};
use ramm_sim::geometry::{Pose, Primitive, Quat, Scene, Shape, Tag, TagSet, Vec3};
use ramm_sim::sensors::{DepthCamera, HeightScanner, Intrinsics, optical_pose};
use std::hint::black_box;

/// A deterministic LCG in [0, 1).
struct Lcg(u64);
impl Lcg {
    fn unit(&mut self) -> f32 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }
    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }
}

fn room() -> Scene {
    let mut rng = Lcg(42);
    let mut prims = Vec::new();
    let wall = |c: Vec3, h: Vec3| Primitive {
        pose: Pose::from_translation(c),
        shape: Shape::Cuboid { half: h },
        tag: Tag::Wall,
    };
    prims.push(wall(Vec3::new(3.05, 0.0, 1.0), Vec3::new(0.05, 3.1, 1.0)));
    prims.push(wall(Vec3::new(-3.05, 0.0, 1.0), Vec3::new(0.05, 3.1, 1.0)));
    prims.push(wall(Vec3::new(0.0, 3.05, 1.0), Vec3::new(3.1, 0.05, 1.0)));
    prims.push(wall(Vec3::new(0.0, -3.05, 1.0), Vec3::new(3.1, 0.05, 1.0)));
    for _ in 0..8 {
        let half = Vec3::new(rng.range(0.1, 0.4), rng.range(0.1, 0.4), rng.range(0.1, 0.5));
        let c = Vec3::new(rng.range(-2.5, 2.5), rng.range(-2.5, 2.5), half.z);
        prims.push(Primitive {
            pose: Pose::new(c, Quat::from_rotation_z(rng.range(0.0, std::f32::consts::PI))),
            shape: Shape::Cuboid { half },
            tag: Tag::Obstacle,
        });
    }
    for i in 0..8 {
        let (r, h) = (rng.range(0.1, 0.3), rng.range(0.2, 0.5));
        let c = Vec3::new(rng.range(-2.5, 2.5), rng.range(-2.5, 2.5), h);
        let tag = if i == 0 { Tag::MovingCylinder } else { Tag::Obstacle };
        prims.push(Primitive {
            pose: Pose::from_translation(c),
            shape: Shape::Cylinder { radius: r, half_height: h },
            tag,
        });
    }
    Scene { prims }
}

/// 64 base poses on a ring, facing various ways, with the head camera on top.
fn poses() -> Vec<(Pose, Pose)> {
    let mut rng = Lcg(7);
    (0..64)
        .map(|_| {
            let yaw = rng.range(-std::f32::consts::PI, std::f32::consts::PI);
            let base =
                Pose::from_xyz_yaw(Vec3::new(rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), 0.0), yaw);
            // hsr_facts: camera at (0.0585, 0.022, 0.9782) in base_link, optical axis (0.866, 0, -0.5).
            let eye = base.transform_point(Vec3::new(0.0585, 0.022, 0.9782));
            let fwd = base.transform_vector(Vec3::new(0.866, 0.0, -0.5));
            (base, optical_pose(eye, fwd, Vec3::Z))
        })
        .collect()
}

fn depth(c: &mut Criterion) {
    let (scene, poses) = (room(), poses());
    let mut out = [0.0f32; DEPTH_LEN];
    let mut g = c.benchmark_group("depth_87x58");
    g.throughput(Throughput::Elements(1));
    for tile in [8, 12, 16] {
        let mut cam = DepthCamera::new(Intrinsics::HSR_HEAD, tile, TagSet::ALL);
        let mut k = 0;
        g.bench_function(BenchmarkId::new("culled", format!("tile{tile}")), |b| {
            b.iter(|| {
                k = (k + 1) % poses.len();
                cam.render(black_box(&scene), &poses[k].1, &mut out);
            })
        });
    }
    let mut cam = DepthCamera::default();
    let mut k = 0;
    g.bench_function(BenchmarkId::new("unculled", "reference"), |b| {
        b.iter(|| {
            k = (k + 1) % poses.len();
            cam.render_unculled(black_box(&scene), &poses[k].1, &mut out);
        })
    });
    g.finish();
}

fn height_scan(c: &mut Criterion) {
    let (scene, poses) = (room(), poses());
    let mut out = [0.0f32; SCAN_LEN];
    let mut g = c.benchmark_group("height_scan_11x11");
    g.throughput(Throughput::Elements(1));
    let mut scan = HeightScanner::default();
    let mut k = 0;
    g.bench_function("culled", |b| {
        b.iter(|| {
            k = (k + 1) % poses.len();
            scan.scan(black_box(&scene), &poses[k].0, &mut out);
        })
    });
    let mut k = 0;
    g.bench_function("naive", |b| {
        b.iter(|| {
            k = (k + 1) % poses.len();
            scan.scan_naive(black_box(&scene), &poses[k].0, &mut out);
        })
    });
    g.finish();
}

criterion_group!(benches, depth, height_scan);
criterion_main!(benches);
