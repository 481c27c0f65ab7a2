//! Reprojecting a real camera's depth image into the policy's camera (`ramm_core::camera`),
//! checked against images rendered analytically for both cameras.

use ramm_core::camera::{Camera, CameraError, Coverage, DepthImage, reproject};
use ramm_core::obs::{DEPTH_H, DEPTH_LEN, DEPTH_W};

const RANGE: (f32, f32) = Camera::XTION_RANGE;

/// The z-depth every pixel of `cam` sees of the surface `z(xn, yn)` (normalised image
/// coordinates), at the pixel centres.
fn render(cam: &Camera, z: impl Fn(f32, f32) -> f32) -> Vec<f32> {
    let mut img = Vec::with_capacity(cam.len());
    for row in 0..cam.height {
        for col in 0..cam.width {
            let xn = (f32::from(col) + 0.5 - cam.cx) / cam.fx;
            let yn = (f32::from(row) + 0.5 - cam.cy) / cam.fy;
            img.push(z(xn, yn));
        }
    }
    img
}

fn run(src: &[f32], from: &Camera, to: &Camera) -> (Vec<f32>, Coverage) {
    let mut out = vec![0.0; DEPTH_LEN];
    let c = reproject(DepthImage::Metres(src), from, usize::from(from.width), RANGE, to, &mut out)
        .unwrap();
    (out, c)
}

#[test]
fn the_same_camera_is_the_identity() {
    let cam = Camera::HSR_HEAD;
    let src = render(&cam, |x, y| 1.0 + 2.0 * (x * x + y * 0.5).abs());
    let (out, c) = run(&src, &cam, &cam);
    assert_eq!(c, Coverage { covered: DEPTH_LEN as u16, valid: DEPTH_LEN as u16 });
    assert_eq!(out, src);
}

#[test]
fn a_wall_seen_by_the_xtion_fills_its_own_policy_camera_and_a_quarter_of_the_trained_one() {
    let xtion = Camera::XTION;
    let wall = render(&xtion, |_, _| 2.0);
    let own = xtion.at_policy_size();
    let (out, c) = run(&wall, &xtion, &own);
    assert_eq!(c, Coverage { covered: DEPTH_LEN as u16, valid: DEPTH_LEN as u16 });
    assert!(out.iter().all(|&d| d == 2.0));
    // The trained 100.8° × 77.7° camera: only the pixels whose centre ray falls inside the
    // Xtion's 60° × 46.8° are covered (counted independently here), the rest are NaN.
    let trained = Camera::HSR_HEAD;
    let (out, c) = run(&wall, &xtion, &trained);
    let (tx, ty) = (320.0 / xtion.fx, 240.0 / xtion.fy);
    let mut inside = 0u16;
    for row in 0..DEPTH_H {
        for col in 0..DEPTH_W {
            let xn = (col as f32 + 0.5 - trained.cx) / trained.fx;
            let yn = (row as f32 + 0.5 - trained.cy) / trained.fy;
            let seen = xn.abs() < tx && yn.abs() < ty;
            inside += u16::from(seen);
            let d = out[row * DEPTH_W + col];
            assert!(if seen { d == 2.0 } else { d.is_nan() }, "({col}, {row}): {d}");
        }
    }
    assert_eq!(c, Coverage { covered: inside, valid: inside });
    assert!((0.25..0.28).contains(&c.covered_fraction()), "{}", c.covered_fraction());
    let (h, v) = xtion.fov_deg();
    assert!((h - 60.0).abs() < 0.01 && (v - 46.83).abs() < 0.01, "{h} {v}");
}

/// A slanted plane (the floor ahead, z = 1.5 / (yn + 0.5), a wall at 6 m behind it):
/// each policy pixel reads the nearest of the source readings in its footprint, so it is at
/// most the surface's depth at its centre and above its depth at the footprint's nearest edge.
#[test]
fn a_slanted_surface_reads_its_nearest_depth_within_each_policy_pixel() {
    let xtion = Camera::XTION;
    let to = xtion.at_policy_size();
    let z = |_: f32, yn: f32| (1.5 / (yn + 0.5)).min(6.0);
    let src = render(&xtion, z);
    let (out, c) = run(&src, &xtion, &to);
    assert_eq!(c.valid, DEPTH_LEN as u16);
    for row in 0..DEPTH_H {
        let yc = (row as f32 + 0.5 - to.cy) / to.fy;
        let y_edge = (row as f32 + 1.0 - to.cy) / to.fy; // nearer edge (z falls with yn)
        for col in 0..DEPTH_W {
            let d = out[row * DEPTH_W + col];
            assert!(d <= z(0.0, yc) + 1e-5, "row {row}: {d} beyond the centre's {}", z(0.0, yc));
            assert!(d >= z(0.0, y_edge) - 1e-5, "row {row}: {d} nearer than the edge");
        }
    }
}

#[test]
fn an_obstacle_thinner_than_a_policy_pixel_is_kept() {
    let xtion = Camera::XTION;
    let mut src = render(&xtion, |_, _| 3.0);
    // One source column at 1 m (a pole 3 mm wide at that distance).
    for row in 0..usize::from(xtion.height) {
        src[row * 640 + 320] = 1.0;
    }
    let (out, _) = run(&src, &xtion, &xtion.at_policy_size());
    let pole: Vec<usize> = (0..DEPTH_W).filter(|&c| out[20 * DEPTH_W + c] == 1.0).collect();
    assert_eq!(pole, vec![43], "the pole shows in the column that holds it");
}

#[test]
fn invalid_readings_become_no_return_and_are_counted() {
    let xtion = Camera::XTION;
    let to = xtion.at_policy_size();
    let n = xtion.len();
    for (what, src) in [
        ("all NaN", vec![f32::NAN; n]),
        ("all zero (no return)", vec![0.0; n]),
        ("a wall at 0.3 m, nearer than the sensor's 0.5 m", vec![0.3; n]),
        ("beyond the range", vec![9.5; n]),
        ("negative", vec![-1.0; n]),
        ("+inf", vec![f32::INFINITY; n]),
    ] {
        let (out, c) = run(&src, &xtion, &to);
        assert_eq!(c, Coverage { covered: DEPTH_LEN as u16, valid: 0 }, "{what}");
        assert!(out.iter().all(|d| d.is_nan()), "{what}");
    }
    // Millimetres (16UC1): 0 is no return, 2000 is 2 m.
    let mm: Vec<u16> = (0..n).map(|i| if i % 2 == 0 { 0 } else { 2000 }).collect();
    let mut out = vec![0.0; DEPTH_LEN];
    let c = reproject(DepthImage::Millimetres(&mm), &xtion, 640, RANGE, &to, &mut out).unwrap();
    assert_eq!(c.valid, DEPTH_LEN as u16, "half valid is more than a quarter");
    assert!(out.iter().all(|&d| d == 2.0));
    // Fewer than a quarter of a footprint valid: no return.
    let sparse: Vec<u16> =
        (0..n).map(|i| if i % 5 == 0 && i / 640 % 5 == 0 { 2000 } else { 0 }).collect();
    let c = reproject(DepthImage::Millimetres(&sparse), &xtion, 640, RANGE, &to, &mut out).unwrap();
    assert_eq!(c.valid, 0);
}

#[test]
fn camera_info_and_bad_sizes() {
    let k = [554.256, 0.0, 319.5, 0.0, 554.256, 239.5, 0.0, 0.0, 1.0];
    assert_eq!(Camera::from_ros(640, 480, &k), Ok(Camera::XTION), "ROS centres are on integers");
    let mut bad = k;
    bad[0] = 0.0;
    assert_eq!(Camera::from_ros(640, 480, &bad), Err(CameraError::Intrinsics));
    bad[0] = f64::NAN;
    assert_eq!(Camera::from_ros(640, 480, &bad), Err(CameraError::Intrinsics));
    assert_eq!(Camera::from_ros(0, 480, &k), Err(CameraError::Intrinsics));
    assert_eq!(Camera::from_ros(70_000, 480, &k), Err(CameraError::Intrinsics));
    let x = Camera::XTION;
    let img = vec![1.0; x.len()];
    let mut out = vec![0.0; DEPTH_LEN];
    let go = |img: &[f32], step, to: &Camera, out: &mut [f32]| {
        reproject(DepthImage::Metres(img), &x, step, RANGE, to, out)
    };
    assert_eq!(go(&img[1..], 640, &x.at_policy_size(), &mut out), Err(CameraError::SourceSize));
    assert_eq!(go(&img, 639, &x.at_policy_size(), &mut out), Err(CameraError::SourceSize));
    assert_eq!(go(&img, 640, &x, &mut out), Err(CameraError::TargetSize));
    assert_eq!(go(&img, 640, &Camera::HSR_HEAD, &mut out[1..]), Err(CameraError::TargetSize));
    // A padded row step reads each row from its start.
    let mut padded = vec![f32::NAN; 648 * 480];
    for r in 0..480 {
        padded[r * 648..r * 648 + 640].fill(1.5);
    }
    let c = go(&padded, 648, &x.at_policy_size(), &mut out).unwrap();
    assert_eq!(c.valid, DEPTH_LEN as u16);
    assert!(out.iter().all(|&d| d == 1.5));
}
