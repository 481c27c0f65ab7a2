//! The depth camera and the height scan: against parry3d ray casts on random scenes, culled vs
//! unculled bit-identity, and hand-checked cases.

mod geometry_support;

use geometry_support::{Rng, inflate, parry_cast, parry_contains, prim, tol};
use ramm_core::obs::{
    DEPTH_H, DEPTH_LEN, DEPTH_MAX, DEPTH_MIN, DEPTH_W, SCAN_LEN, SCAN_SIDE, SCAN_SPACING,
};
use ramm_sim::geometry::{Pose, Primitive, Quat, Scene, Shape, Tag, TagSet, Vec3, cast_floor};
use ramm_sim::sensors::{
    CameraModel, DEPTH_NOISE, DepthCamera, HeightScanner, Intrinsics, SCAN_OFFSET, add_depth_noise,
    drop_returns, optical_pose,
};

/// A random 6×6 m room: 4 walls, boxes (yawed or fully rotated), vertical cylinders, capsules
/// and spheres at any rotation, some tagged as robot links or the moving cylinder.
fn random_scene(rng: &mut Rng) -> Scene {
    let mut prims = Vec::new();
    let wall =
        |c: Vec3, h: Vec3| prim(Shape::Cuboid { half: h }, Pose::from_translation(c), Tag::Wall);
    prims.push(wall(Vec3::new(3.05, 0.0, 1.0), Vec3::new(0.05, 3.1, 1.0)));
    prims.push(wall(Vec3::new(-3.05, 0.0, 1.0), Vec3::new(0.05, 3.1, 1.0)));
    prims.push(wall(Vec3::new(0.0, 3.05, 1.0), Vec3::new(3.1, 0.05, 1.0)));
    prims.push(wall(Vec3::new(0.0, -3.05, 1.0), Vec3::new(3.1, 0.05, 1.0)));
    let n = 6 + rng.below(14);
    for _ in 0..n {
        let xy = Vec3::new(rng.range(-2.8, 2.8), rng.range(-2.8, 2.8), 0.0);
        let p = match rng.below(5) {
            0 => {
                let half =
                    Vec3::new(rng.range(0.05, 0.5), rng.range(0.05, 0.5), rng.range(0.05, 0.6));
                prim(
                    Shape::Cuboid { half },
                    Pose::new(xy + Vec3::Z * half.z, rng.yaw()),
                    Tag::Obstacle,
                )
            }
            1 => {
                let half =
                    Vec3::new(rng.range(0.05, 0.4), rng.range(0.05, 0.4), rng.range(0.05, 0.4));
                prim(
                    Shape::Cuboid { half },
                    Pose::new(xy + Vec3::Z * rng.range(0.1, 1.5), rng.rotation()),
                    Tag::Obstacle,
                )
            }
            2 => {
                let (r, h) = (rng.range(0.05, 0.4), rng.range(0.1, 0.6));
                let tag = if rng.below(3) == 0 { Tag::MovingCylinder } else { Tag::Obstacle };
                prim(
                    Shape::Cylinder { radius: r, half_height: h },
                    Pose::new(xy + Vec3::Z * h, rng.yaw()),
                    tag,
                )
            }
            3 => {
                let shape = Shape::Capsule {
                    radius: rng.range(0.03, 0.2),
                    half_length: rng.range(0.0, 0.4),
                };
                prim(
                    shape,
                    Pose::new(xy + Vec3::Z * rng.range(0.2, 1.5), rng.rotation()),
                    Tag::Robot,
                )
            }
            _ => prim(
                Shape::Sphere { radius: rng.range(0.03, 0.3) },
                Pose::from_translation(xy + Vec3::Z * rng.range(0.1, 1.5)),
                Tag::Obstacle,
            ),
        };
        prims.push(p);
    }
    Scene { prims }
}

/// A camera pose inside the room, outside every primitive (by 1 cm), looking 0–60° down.
fn random_camera(rng: &mut Rng, scene: &Scene) -> Pose {
    loop {
        let pos = Vec3::new(rng.range(-2.7, 2.7), rng.range(-2.7, 2.7), rng.range(0.3, 1.6));
        let inside = scene
            .prims
            .iter()
            .any(|p| parry_contains(&Primitive { shape: inflate(p.shape, 0.01), ..*p }, pos));
        if inside {
            continue;
        }
        let (yaw, pitch) = (rng.range(-3.2, 3.2), rng.range(0.0, 1.05));
        let fwd = Vec3::new(yaw.cos() * pitch.cos(), yaw.sin() * pitch.cos(), -pitch.sin());
        return optical_pose(pos, fwd, Vec3::Z);
    }
}

/// The reference z-depth of pixel `i`: the nearest parry cast (and the analytic floor), clipped.
fn parry_depth(cam: &DepthCamera, scene: &Scene, pose: &Pose, i: usize) -> f32 {
    let d = cam.ray_dir(i);
    let dir = pose.rotation * d;
    let t_max = DEPTH_MAX / d.z;
    let mut best = cast_floor(pose.translation, dir, t_max);
    for p in &scene.prims {
        if let Some(t) = parry_cast(p, pose.translation, dir, t_max)
            && best.is_none_or(|b| t < b)
        {
            best = Some(t);
        }
    }
    best.map_or(DEPTH_MAX, |t| (t * d.z).max(DEPTH_MIN).min(DEPTH_MAX))
}

fn scaled(scene: &Scene, delta: f32) -> Scene {
    Scene {
        prims: scene
            .prims
            .iter()
            .map(|p| Primitive { shape: inflate(p.shape, delta), ..*p })
            .collect(),
    }
}

/// The depth image matches parry ray casts within 1 mm on random scenes. Pixels that differ are
/// allowed only on silhouettes and grazing surfaces: where growing vs shrinking every shape by
/// 1 mm moves our own reading by more than 1 cm.
#[test]
fn depth_matches_parry_on_random_scenes() {
    let mut rng = Rng::new(2024);
    let mut cam = DepthCamera::default();
    let (mut img, mut grown, mut shrunk) =
        ([0.0f32; DEPTH_LEN], [0.0f32; DEPTH_LEN], [0.0f32; DEPTH_LEN]);
    let (mut compared, mut silhouette, mut worst) = (0usize, 0usize, 0.0f32);
    for _ in 0..12 {
        let scene = random_scene(&mut rng);
        let pose = random_camera(&mut rng, &scene);
        cam.render(&scene, &pose, &mut img);
        cam.render(&scaled(&scene, 1e-3), &pose, &mut grown);
        cam.render(&scaled(&scene, -1e-3), &pose, &mut shrunk);
        for i in 0..DEPTH_LEN {
            let want = parry_depth(&cam, &scene, &pose, i);
            let err = (img[i] - want).abs();
            if err <= tol::MM {
                worst = worst.max(err);
                compared += 1;
            } else {
                assert!(
                    (grown[i] - shrunk[i]).abs() > 1e-2,
                    "pixel ({}, {}): {} vs parry {want}, not a silhouette; {pose:?}",
                    i % DEPTH_W,
                    i / DEPTH_W,
                    img[i]
                );
                silhouette += 1;
            }
        }
    }
    eprintln!(
        "{compared} pixels within {worst:e} m of parry, {silhouette} silhouette pixels differ"
    );
    assert!(silhouette * 200 < compared, "{silhouette} of {compared}");
}

/// Tile culling changes nothing: bit-identical images for several tile sizes, scenes and poses,
/// the robot's links and the moving cylinder included.
#[test]
fn culled_equals_unculled_bitwise() {
    let mut rng = Rng::new(99);
    let mut reference = DepthCamera::default();
    let mut cams: Vec<DepthCamera> = [1, 5, 8, 12, 16, 87]
        .iter()
        .map(|&t| DepthCamera::new(Intrinsics::HSR_HEAD, t, TagSet::ALL))
        .collect();
    let (mut a, mut b) = ([0.0f32; DEPTH_LEN], [0.0f32; DEPTH_LEN]);
    for _ in 0..40 {
        let scene = random_scene(&mut rng);
        let pose = random_camera(&mut rng, &scene);
        reference.render_unculled(&scene, &pose, &mut a);
        for cam in &mut cams {
            cam.render(&scene, &pose, &mut b);
            for i in 0..DEPTH_LEN {
                assert_eq!(a[i].to_bits(), b[i].to_bits(), "pixel {i}");
            }
        }
    }
}

/// 1 m above the floor looking straight down: every pixel reads 1 m of z-depth (a plane parallel
/// to the image plane has constant z-depth, whatever the ray's angle).
#[test]
fn floor_from_one_metre_reads_one_metre() {
    let mut cam = DepthCamera::default();
    let pose = optical_pose(Vec3::new(0.3, -0.2, 1.0), -Vec3::Z, Vec3::X);
    let mut img = [0.0f32; DEPTH_LEN];
    cam.render(&Scene::default(), &pose, &mut img);
    for (i, &v) in img.iter().enumerate() {
        assert!((v - 1.0).abs() < 1e-5, "pixel {i}: {v}");
    }
}

/// Camera 1 m up looking along +x at a wall whose face is at x = 2: rows whose ray slope
/// `s = (row + 0.5 − 29)/36` is below 1/2 see the wall at z-depth 2; the lower rows meet the
/// floor first, at z-depth `1/s`. Columns are all alike.
#[test]
fn wall_and_floor_hand_checked() {
    let mut cam = DepthCamera::default();
    let pose = optical_pose(Vec3::new(0.0, 0.0, 1.0), Vec3::X, Vec3::Z);
    let wall = prim(
        Shape::Cuboid { half: Vec3::new(0.1, 20.0, 20.0) },
        Pose::from_translation(Vec3::new(2.1, 0.0, 0.0)),
        Tag::Wall,
    );
    let scene = Scene { prims: vec![wall] };
    let mut img = [0.0f32; DEPTH_LEN];
    cam.render(&scene, &pose, &mut img);
    for row in 0..DEPTH_H {
        let s = (row as f32 + 0.5 - 29.0) / 36.0;
        let want = if s > 0.5 { 1.0 / s } else { 2.0 };
        for col in 0..DEPTH_W {
            let v = img[row * DEPTH_W + col];
            assert!((v - want).abs() < 1e-5, "({col}, {row}): {v} vs {want}");
        }
    }
    // Rows 0..=46 see the wall (s ≤ 0.486), row 47 onwards the floor (s ≥ 0.514).
    assert!((img[46 * DEPTH_W] - 2.0).abs() < 1e-5);
    assert!(img[47 * DEPTH_W] < 1.99);
    // Image x is world −y: an object to the robot's right (−y) shows in the right half.
    let post = prim(
        Shape::Cylinder { radius: 0.1, half_height: 2.0 },
        Pose::from_translation(Vec3::new(1.5, -0.6, 0.0)),
        Tag::Obstacle,
    );
    cam.render(&Scene { prims: vec![wall, post] }, &pose, &mut img);
    let row = 20 * DEPTH_W;
    let col_hit = (0..DEPTH_W).filter(|&c| img[row + c] < 1.9).collect::<Vec<_>>();
    assert!(!col_hit.is_empty() && col_hit.iter().all(|&c| c > 43), "{col_hit:?}");
    // The post's near face at x = 1.4 along the axis of its column: col (0.6/1.5 → u = 43.5 + 36·0.4).
    assert!((img[row + 57] - 1.4).abs() < 0.02, "{}", img[row + 57]);
}

/// Clipping: nearer than 0.1 m reads 0.1; nothing within 10 m reads 10.
#[test]
fn clipping_and_no_return() {
    let mut cam = DepthCamera::default();
    let mut img = [0.0f32; DEPTH_LEN];
    let up = optical_pose(Vec3::new(0.0, 0.0, 1.0), Vec3::Z, Vec3::X);
    cam.render(&Scene::default(), &up, &mut img);
    assert!(img.iter().all(|&v| v == DEPTH_MAX));
    let near = prim(
        Shape::Cuboid { half: Vec3::new(0.01, 5.0, 5.0) },
        Pose::from_translation(Vec3::new(0.06, 0.0, 1.0)),
        Tag::Robot,
    );
    let ahead = optical_pose(Vec3::new(0.0, 0.0, 1.0), Vec3::X, Vec3::Z);
    cam.render(&Scene { prims: vec![near] }, &ahead, &mut img);
    assert!(img.iter().all(|&v| v == DEPTH_MIN));
    // A wall 12 m away is beyond the clip range: 10 m, like no return.
    let far = prim(
        Shape::Cuboid { half: Vec3::new(0.1, 50.0, 0.5) },
        Pose::from_translation(Vec3::new(12.1, 0.0, 1.0)),
        Tag::Wall,
    );
    cam.render(&Scene { prims: vec![far] }, &ahead, &mut img);
    assert_eq!(img[29 * DEPTH_W + 43], DEPTH_MAX);
}

/// Self-view: a link containing the camera (the head capsule) is invisible, other robot links are
/// seen; a filter without `Tag::Robot` hides them all.
#[test]
fn self_view_and_tag_filter() {
    let pose = optical_pose(Vec3::new(0.0, 0.0, 1.0), Vec3::new(1.0, 0.0, -0.6), Vec3::Z);
    let head = prim(
        Shape::Capsule { radius: 0.12, half_length: 0.05 },
        Pose::from_translation(Vec3::new(0.0, 0.0, 0.98)),
        Tag::Robot,
    );
    let arm = prim(
        Shape::Capsule { radius: 0.05, half_length: 0.2 },
        Pose::new(Vec3::new(0.5, 0.0, 0.5), Quat::from_rotation_x(1.57)),
        Tag::Robot,
    );
    let cylinder = prim(
        Shape::Cylinder { radius: 0.15, half_height: 0.2 },
        Pose::from_translation(Vec3::new(1.2, 0.5, 0.2)),
        Tag::MovingCylinder,
    );
    let mut cam = DepthCamera::default();
    let (mut with, mut without, mut bare) =
        ([0.0f32; DEPTH_LEN], [0.0f32; DEPTH_LEN], [0.0f32; DEPTH_LEN]);
    cam.render(&Scene { prims: vec![head, arm, cylinder] }, &pose, &mut with);
    cam.render(&Scene { prims: vec![arm, cylinder] }, &pose, &mut without);
    assert_eq!(with, without, "the head capsule around the camera must not be seen");
    cam.render(&Scene::default(), &pose, &mut bare);
    assert_ne!(with, bare, "the arm and the cylinder are seen");
    let mut blind = DepthCamera::new(
        Intrinsics::HSR_HEAD,
        8,
        TagSet::ALL.without(Tag::Robot).without(Tag::MovingCylinder),
    );
    blind.render(&Scene { prims: vec![head, arm, cylinder] }, &pose, &mut with);
    assert_eq!(with, bare);
}

#[test]
fn optical_pose_axes() {
    let p = optical_pose(Vec3::new(1.0, 2.0, 3.0), Vec3::X, Vec3::Z);
    assert!((p.transform_vector(Vec3::Z) - Vec3::X).length() < 1e-6, "z forward");
    assert!((p.transform_vector(Vec3::X) + Vec3::Y).length() < 1e-6, "x right = world -y");
    assert!((p.transform_vector(Vec3::Y) + Vec3::Z).length() < 1e-6, "y down");
    // The HSR head: 30° down.
    let head = optical_pose(Vec3::ZERO, Vec3::new(0.866, 0.0, -0.5), Vec3::Z);
    assert!(
        (head.transform_vector(Vec3::Z) - Vec3::new(0.866, 0.0, -0.5).normalize()).length() < 1e-6
    );
}

#[test]
fn noise_is_uniform_in_range_and_uses_the_callers_stream() {
    let mut img = [1.0f32; DEPTH_LEN];
    add_depth_noise(&mut img, DEPTH_NOISE, &mut || 0.0);
    assert!(img.iter().all(|&v| (v - (1.0 - DEPTH_NOISE)).abs() < 1e-6));
    let mut img = [1.0f32; DEPTH_LEN];
    add_depth_noise(&mut img, DEPTH_NOISE, &mut || 0.5);
    assert!(img.iter().all(|&v| v == 1.0));
    let mut rng = Rng::new(4);
    let mut calls = 0;
    let mut img = [5.0f32; DEPTH_LEN];
    add_depth_noise(&mut img, DEPTH_NOISE, &mut || {
        calls += 1;
        rng.unit()
    });
    assert_eq!(calls, DEPTH_LEN);
    assert!(img.iter().all(|&v| (v - 5.0).abs() <= DEPTH_NOISE));
    let mean = img.iter().map(|&v| v - 5.0).sum::<f32>() / DEPTH_LEN as f32;
    assert!(mean.abs() < 0.005, "{mean}");
}

/// The Xtion model: its field of view at 87×58 (a floor 1 m below still reads 1 m everywhere),
/// readings outside 0.5–9.2 m and 2 % of the pixels become "no return"; the authors' camera
/// drops nothing and draws nothing from the stream.
#[test]
fn the_xtion_model_sees_its_field_of_view_and_loses_its_returns() {
    let x = CameraModel::Xtion;
    let (h, v) = x.camera().fov_deg();
    assert!((h - 60.0).abs() < 0.1 && (v - 46.8).abs() < 0.1, "{h} x {v}");
    let mut cam = DepthCamera::new(x.intrinsics(), ramm_sim::sensors::DEFAULT_TILE, TagSet::ALL);
    let pose = optical_pose(Vec3::new(0.3, -0.2, 1.0), -Vec3::Z, Vec3::X);
    let mut img = [0.0f32; DEPTH_LEN];
    cam.render(&Scene::default(), &pose, &mut img);
    assert!(img.iter().all(|&v| (v - 1.0).abs() < 1e-5));
    // Range: 0.4 m and 9.5 m are lost, 0.5, 1 and 9.2 m kept.
    let mut px = [0.4, 0.5, 1.0, 9.2, 9.5];
    drop_returns(&mut px, x.range(), 0.0, &mut || unreachable!("no dropout, no draw"));
    assert_eq!(px, [DEPTH_MAX, 0.5, 1.0, 9.2, DEPTH_MAX]);
    // Dropout: about 2 % of a large sample.
    let mut rng = Rng::new(9);
    let mut img = vec![1.0f32; 100 * DEPTH_LEN];
    drop_returns(&mut img, x.range(), x.dropout(), &mut || rng.unit());
    let lost = img.iter().filter(|&&v| v == DEPTH_MAX).count() as f64 / img.len() as f64;
    assert!((lost - 0.02).abs() < 0.002, "{lost}");
    // The authors' camera: nothing lost, nothing drawn.
    let h = CameraModel::HsrHead;
    let mut img = [0.05f32, 12.0, 1.0];
    drop_returns(&mut img, h.range(), h.dropout(), &mut || unreachable!());
    assert_eq!(img, [0.05, 12.0, 1.0]);
    assert_eq!(CameraModel::from_name("xtion"), Some(x));
    assert_eq!(CameraModel::from_name(h.name()), Some(h));
    assert_eq!(CameraModel::from_name("kinect"), None);
}

/// Flat floor: every reading is `0 − 0 − 0.5` for a base on the floor, whatever its yaw.
#[test]
fn height_scan_flat_floor() {
    let mut scan = HeightScanner::default();
    let mut out = [0.0f32; SCAN_LEN];
    for yaw in [0.0, 0.7, -2.5] {
        scan.scan(&Scene::default(), &Pose::from_xyz_yaw(Vec3::new(1.0, -2.0, 0.0), yaw), &mut out);
        assert!(out.iter().all(|&v| v == -SCAN_OFFSET), "{out:?}");
    }
}

/// A 0.3 m box ahead-left of the base covers known cells (x inner, y to the left): they read
/// −0.5 − 0.3; rotating the base by 90° moves the same box out of view. The moving cylinder and
/// robot links are not seen by default.
#[test]
fn height_scan_box_of_known_height() {
    // Covers base-frame x ∈ [0.95, 1.45], y ∈ [0.25, 0.55]: ix = 5 + (x − 0.8)/0.16 ∈ {6, 7, 8, 9}
    // (x = 0.96, 1.12, 1.28, 1.44), iy ∈ {7, 8, 9} (y = 0.32, 0.48; 0.16 is outside, 0.64 too):
    // iy ∈ {7, 8}.
    let box_ = prim(
        Shape::Cuboid { half: Vec3::new(0.25, 0.15, 0.15) },
        Pose::from_translation(Vec3::new(1.2, 0.4, 0.15)),
        Tag::Obstacle,
    );
    let cyl = prim(
        Shape::Cylinder { radius: 0.15, half_height: 0.2 },
        Pose::from_translation(Vec3::new(0.5, -0.5, 0.2)),
        Tag::MovingCylinder,
    );
    let link = prim(
        Shape::Capsule { radius: 0.05, half_length: 0.1 },
        Pose::from_translation(Vec3::new(0.8, 0.0, 0.6)),
        Tag::Robot,
    );
    let scene = Scene { prims: vec![box_, cyl, link] };
    let mut scan = HeightScanner::default();
    let mut out = [0.0f32; SCAN_LEN];
    scan.scan(&scene, &Pose::IDENTITY, &mut out);
    for iy in 0..SCAN_SIDE {
        for ix in 0..SCAN_SIDE {
            let on_box = (6..=9).contains(&ix) && (7..=8).contains(&iy);
            let want = if on_box { -0.5 - 0.3 } else { -0.5 };
            let v = out[iy * SCAN_SIDE + ix];
            assert!((v - want).abs() < 1e-5, "({ix}, {iy}): {v} vs {want}");
        }
    }
    // Turned left by 90°, the grid lies along +y: the box (x ≈ 1.2) is outside it.
    scan.scan(&scene, &Pose::from_xyz_yaw(Vec3::ZERO, std::f32::consts::FRAC_PI_2), &mut out);
    assert!(out.iter().all(|&v| (v + 0.5).abs() < 1e-5));
    // With the cylinder in the filter, it shows: its top at 0.4 m reads -0.9.
    let mut all = HeightScanner::new(TagSet::ALL.without(Tag::Robot), SCAN_OFFSET);
    all.scan(&scene, &Pose::IDENTITY, &mut out);
    // Cell ix = 3 (x = 0.48), iy = 2 (y = -0.48) is on the cylinder.
    assert!((out[2 * SCAN_SIDE + 3] + 0.9).abs() < 1e-5, "{}", out[2 * SCAN_SIDE + 3]);
    // offset 0: the floor reads 0 and the box −0.3.
    let mut zero = HeightScanner::new(HeightScanner::default().tags, 0.0);
    zero.scan(&scene, &Pose::IDENTITY, &mut out);
    assert!((out[7 * SCAN_SIDE + 6] + 0.3).abs() < 1e-5 && out[0] == 0.0);
}

/// Ray origins: centred SCAN_AHEAD ahead, spacing SCAN_SPACING, x inner, 20 m above the base.
#[test]
fn height_scan_ray_layout() {
    let mut o = [Vec3::ZERO; SCAN_LEN];
    HeightScanner::ray_origins(
        &Pose::from_xyz_yaw(Vec3::new(1.0, 1.0, 0.0), std::f32::consts::FRAC_PI_2),
        &mut o,
    );
    let centre = o[SCAN_LEN / 2];
    assert!((centre - Vec3::new(1.0, 1.8, 20.0)).length() < 1e-5, "{centre}");
    // x inner: index +1 moves forward (world +y at yaw 90°); +SCAN_SIDE moves left (world −x).
    assert!((o[SCAN_LEN / 2 + 1] - centre - Vec3::new(0.0, SCAN_SPACING, 0.0)).length() < 1e-5);
    assert!(
        (o[SCAN_LEN / 2 + SCAN_SIDE] - centre - Vec3::new(-SCAN_SPACING, 0.0, 0.0)).length() < 1e-5
    );
}

/// A grid centred on the base (`with_ahead(0)`) sees an obstacle beside the base, behind the
/// authors' grid's first row, which the default grid does not; culled and naive scans agree.
#[test]
fn height_scan_centred_on_the_base_sees_its_sides() {
    // A 0.3 m box centred 0.2 m behind and 0.5 m to the left of the base.
    let box_ = prim(
        Shape::Cuboid { half: Vec3::new(0.1, 0.1, 0.15) },
        Pose::from_translation(Vec3::new(-0.2, 0.5, 0.15)),
        Tag::Obstacle,
    );
    let scene = Scene { prims: vec![box_] };
    let (mut ahead, mut centred) = ([0.0f32; SCAN_LEN], [0.0f32; SCAN_LEN]);
    HeightScanner::default().scan(&scene, &Pose::IDENTITY, &mut ahead);
    assert!(ahead.iter().all(|&v| (v + 0.5).abs() < 1e-5), "the default grid starts at x = 0");
    let mut c = HeightScanner::default().with_ahead(0.0);
    c.scan(&scene, &Pose::IDENTITY, &mut centred);
    // Rays at x = -0.16 (ix = 4) and y = 0.48 (iy = 8) lie on the box's top (0.3 m).
    assert!((centred[8 * SCAN_SIDE + 4] + 0.8).abs() < 1e-5, "{}", centred[8 * SCAN_SIDE + 4]);
    assert_eq!(centred.iter().filter(|&&v| v < -0.6).count(), 1, "one ray on the box");
    let mut naive = [0.0f32; SCAN_LEN];
    c.scan_naive(&scene, &Pose::IDENTITY, &mut naive);
    assert_eq!(centred.map(f32::to_bits), naive.map(f32::to_bits));
}

/// The culled scan equals the scene-wide filtered cast bit for bit, on random scenes and poses.
#[test]
fn height_scan_culled_equals_naive() {
    let mut rng = Rng::new(8);
    let mut scan = HeightScanner::default();
    let (mut a, mut b) = ([0.0f32; SCAN_LEN], [0.0f32; SCAN_LEN]);
    for _ in 0..200 {
        let scene = random_scene(&mut rng);
        let base = Pose::from_xyz_yaw(
            Vec3::new(rng.range(-2.5, 2.5), rng.range(-2.5, 2.5), 0.0),
            rng.range(-3.2, 3.2),
        );
        scan.scan(&scene, &base, &mut a);
        scan.scan_naive(&scene, &base, &mut b);
        assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits));
    }
}
