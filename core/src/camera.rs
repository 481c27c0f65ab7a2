//! Depth cameras: the pinhole model of a depth image, and the reprojection of a real camera's
//! image into the camera a policy was trained with.
//!
//! **Convention.** Pixel `(col, row)` covers `[col, col + 1) × [row, row + 1)` in image
//! coordinates and looks along `((col + 0.5 − cx)/fx, (row + 0.5 − cy)/fy, 1)` in the optical
//! frame (z forward, x right, y down) — the simulator's camera. ROS's `camera_info` puts pixel
//! centres on integers instead: [`Camera::from_ros`] converts (`cx = K[2] + 0.5`).
//!
//! **Reprojection** ([`reproject`]). Two cameras at the same optical frame see a point at the
//! same z-depth, so the policy's pixel takes the z-depth of the source pixels inside its
//! footprint — the source rectangle its own pixel square maps to — not a resize of the image:
//! a camera with another field of view, resolution or principal point lands where the trained
//! camera would have seen. Of the footprint's pixels, the **nearest** valid reading is taken
//! (an obstacle thinner than a policy pixel is kept, not averaged away), when at least a quarter
//! of them are valid.
//!
//! **Invalid pixels.** A source reading is invalid when it is not finite, not above zero (the
//! Xtion's and OpenNI's "no return" is 0) or outside the sensor's range (`range`; the HSR's head
//! Xtion returns nothing nearer than 0.5 m). A policy pixel whose footprint has fewer than a
//! quarter valid readings, or that lies outside the source's field of view, is NaN — the
//! observation's "no return", read as [`DEPTH_MAX`](crate::obs::DEPTH_MAX) — and counted in the
//! returned [`Coverage`]. A frame made mostly of such pixels (a covered lens, a wall nearer
//! than the sensor's minimum range) is stopped by the control loop's blind-camera rule
//! ([`crate::control::SafeReason::DepthBlind`]); a camera that covers less of the trained field
//! of view than a deployment accepts is refused before it starts, by [`Coverage::covered`].

use crate::obs::{DEPTH_H, DEPTH_LEN, DEPTH_W};

/// A pinhole depth camera: image size, focal lengths and principal point in pixels (see the
/// module's convention).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Columns.
    pub width: u16,
    /// Rows.
    pub height: u16,
    /// Focal length along x (columns), pixels.
    pub fx: f32,
    /// Focal length along y (rows), pixels.
    pub fy: f32,
    /// Principal point, columns (the image centre is `width / 2`).
    pub cx: f32,
    /// Principal point, rows.
    pub cy: f32,
}

impl Camera {
    /// The camera the shipped policies were trained with: the authors' simulated 87×58 head
    /// camera (24 mm focal length over a 58 mm aperture: fx = fy = 36, a 100.8° × 77.7° field of
    /// view).
    pub const HSR_HEAD: Camera =
        Camera { width: 87, height: 58, fx: 36.0, fy: 36.0, cx: 43.5, cy: 29.0 };

    /// The HSR-B's head RGB-D sensor (ASUS Xtion PRO LIVE) as its URDF models it: 640×480 over
    /// a 60° (1.047 rad) horizontal field of view, square pixels, centred (fx = fy = 320 /
    /// tan 30° = 554.26; 46.8° vertically). A real robot's `camera_info` supersedes it.
    pub const XTION: Camera =
        Camera { width: 640, height: 480, fx: 554.256, fy: 554.256, cx: 320.0, cy: 240.0 };

    /// The HSR-B's head sensor's range of valid readings in metres (the URDF's point-cloud
    /// cut-off).
    pub const XTION_RANGE: (f32, f32) = (0.5, 9.2);

    /// A camera from a ROS `sensor_msgs/CameraInfo`: its `width`, `height` and row-major `K`
    /// (`[fx, 0, cx, 0, fy, cy, 0, 0, 1]`, pixel centres on integers).
    ///
    /// # Errors
    /// [`CameraError::Intrinsics`] for a non-positive or non-finite focal length, a non-finite
    /// principal point or an empty image.
    pub fn from_ros(width: u32, height: u32, k: &[f64; 9]) -> Result<Camera, CameraError> {
        let (Ok(w), Ok(h)) = (u16::try_from(width), u16::try_from(height)) else {
            return Err(CameraError::Intrinsics);
        };
        let c = Camera {
            width: w,
            height: h,
            fx: k[0] as f32,
            fy: k[4] as f32,
            cx: (k[2] + 0.5) as f32,
            cy: (k[5] + 0.5) as f32,
        };
        c.check()?;
        Ok(c)
    }

    /// The same field of view and principal point at the policy's 87×58 (the camera a policy
    /// for this sensor is trained with).
    pub fn at_policy_size(&self) -> Camera {
        let (sx, sy) =
            (DEPTH_W as f32 / f32::from(self.width), DEPTH_H as f32 / f32::from(self.height));
        Camera {
            width: DEPTH_W as u16,
            height: DEPTH_H as u16,
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: self.cx * sx,
            cy: self.cy * sy,
        }
    }

    /// Full horizontal and vertical field of view in degrees (principal point centred).
    pub fn fov_deg(&self) -> (f32, f32) {
        let half = |n: u16, f: f32| libm::atanf(f32::from(n) / 2.0 / f);
        (
            2.0 * half(self.width, self.fx).to_degrees(),
            2.0 * half(self.height, self.fy).to_degrees(),
        )
    }

    /// Pixels in one image.
    pub fn len(&self) -> usize {
        usize::from(self.width) * usize::from(self.height)
    }

    /// Whether the image has no pixels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn check(&self) -> Result<(), CameraError> {
        let focal = |f: f32| f.is_finite() && f > 0.0;
        if self.is_empty()
            || !focal(self.fx)
            || !focal(self.fy)
            || !self.cx.is_finite()
            || !self.cy.is_finite()
        {
            return Err(CameraError::Intrinsics);
        }
        Ok(())
    }
}

/// A depth image's pixels, row-major with `step` elements from one row to the next.
#[derive(Clone, Copy, Debug)]
pub enum DepthImage<'a> {
    /// Metres (ROS `32FC1`).
    Metres(&'a [f32]),
    /// Millimetres (ROS `16UC1`; 0 is no return).
    Millimetres(&'a [u16]),
}

impl DepthImage<'_> {
    fn len(&self) -> usize {
        match self {
            DepthImage::Metres(p) => p.len(),
            DepthImage::Millimetres(p) => p.len(),
        }
    }

    /// The reading at `i` in metres (NaN where there is none).
    fn metres(&self, i: usize) -> f32 {
        match self {
            DepthImage::Metres(p) => p.get(i).copied().unwrap_or(f32::NAN),
            DepthImage::Millimetres(p) => p.get(i).map_or(f32::NAN, |&v| f32::from(v) * 1e-3),
        }
    }
}

/// What a reprojection filled: policy pixels inside the source's field of view, and of those
/// the ones with a valid reading.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Coverage {
    /// Policy pixels whose centre the source camera sees.
    pub covered: u16,
    /// Covered pixels with enough valid readings (the others are NaN).
    pub valid: u16,
}

impl Coverage {
    /// The fraction of the policy's field of view the source camera covers.
    pub fn covered_fraction(&self) -> f32 {
        f32::from(self.covered) / DEPTH_LEN as f32
    }
}

/// Why a reprojection was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CameraError {
    /// A focal length that is not positive and finite, a non-finite principal point, or an
    /// empty image.
    Intrinsics,
    /// The target camera is not the policy's 87×58, or `out` is not 87 × 58 long.
    TargetSize,
    /// The source pixels do not fill `height` rows of `step` (≥ `width`) elements.
    SourceSize,
}

impl core::fmt::Display for CameraError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            CameraError::Intrinsics => "camera intrinsics not positive and finite",
            CameraError::TargetSize => "the target is not the policy's 87x58 depth image",
            CameraError::SourceSize => "the depth image is smaller than its size and row step",
        })
    }
}

impl core::error::Error for CameraError {}

/// Reprojects the depth image `src` of camera `from` (rows `step` elements apart; readings
/// valid within `range` metres) into the policy's 87×58 z-depth `out` as camera `to` would see
/// it, by the rules of the module documentation. Returns what was covered.
///
/// # Errors
/// [`CameraError`] for bad intrinsics, a target that is not 87×58, or too few source pixels.
pub fn reproject(
    src: DepthImage<'_>,
    from: &Camera,
    step: usize,
    range: (f32, f32),
    to: &Camera,
    out: &mut [f32],
) -> Result<Coverage, CameraError> {
    from.check()?;
    to.check()?;
    if usize::from(to.width) != DEPTH_W
        || usize::from(to.height) != DEPTH_H
        || out.len() != DEPTH_LEN
    {
        return Err(CameraError::TargetSize);
    }
    let (w, h) = (usize::from(from.width), usize::from(from.height));
    if step < w || src.len() < step * (h - 1) + w {
        return Err(CameraError::SourceSize);
    }
    // Source pixel indices whose centres lie in [a, b) (image coordinates), clipped to `n`;
    // when none does (a footprint smaller than a source pixel), the pixel under `centre`.
    let span = |a: f32, b: f32, centre: f32, n: usize| -> Option<(usize, usize)> {
        let lo = libm::ceilf(a - 0.5).max(0.0);
        let hi = libm::ceilf(b - 0.5).min(n as f32);
        if lo < hi {
            Some((lo as usize, hi as usize))
        } else if centre >= 0.0 && centre < n as f32 {
            let c = centre as usize;
            Some((c, c + 1))
        } else {
            None
        }
    };
    let mut cov = Coverage::default();
    for (row, line) in out.chunks_exact_mut(DEPTH_W).enumerate() {
        // The policy pixel's rows in the source: its square's edges through the source camera.
        let y = |r: f32| (r - to.cy) / to.fy * from.fy + from.cy;
        let (v0, v1, vc) = (y(row as f32), y(row as f32 + 1.0), y(row as f32 + 0.5));
        for (col, o) in line.iter_mut().enumerate() {
            let x = |c: f32| (c - to.cx) / to.fx * from.fx + from.cx;
            let (u0, u1, uc) = (x(col as f32), x(col as f32 + 1.0), x(col as f32 + 0.5));
            *o = f32::NAN;
            let inside = uc >= 0.0 && uc < w as f32 && vc >= 0.0 && vc < h as f32;
            let (Some((ua, ub)), Some((va, vb)), true) =
                (span(u0, u1, uc, w), span(v0, v1, vc, h), inside)
            else {
                continue;
            };
            cov.covered += 1;
            let (mut seen, mut good, mut nearest) = (0u32, 0u32, f32::INFINITY);
            for v in va..vb {
                for u in ua..ub {
                    let d = src.metres(v * step + u);
                    seen += 1;
                    if d.is_finite() && d > 0.0 && d >= range.0 && d <= range.1 {
                        good += 1;
                        nearest = nearest.min(d);
                    }
                }
            }
            if good > 0 && 4 * good >= seen {
                *o = nearest;
                cov.valid += 1;
            }
        }
    }
    Ok(cov)
}
