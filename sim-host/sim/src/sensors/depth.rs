//! The head depth camera: an 87×58 z-depth image by analytic ray casting, with tile frustum
//! culling.
//!
//! **Camera model.** Pinhole, intrinsics [`Intrinsics::HSR_HEAD`] (the authors' IsaacLab
//! TiledCamera: focal 24 mm over a 58 mm aperture at 87 px, so fx = fy = 36 px, cx = 43.5,
//! cy = 29; `sim-host/assets/hsr/hsr_facts.yaml`, `head_camera.authors_tiled_depth_camera`). Pixel
//! `(col, row)` has its centre at `(col + 0.5, row + 0.5)` and looks along
//! `((col + 0.5 − cx)/fx, (row + 0.5 − cy)/fy, 1)` in the optical frame (z forward, x right,
//! y down). The pose passed to [`DepthCamera::render`] is the optical frame's pose in the world.
//!
//! **Output.** z-depth (distance along the optical axis, IsaacLab's `distance_to_image_plane`),
//! row-major `out[row * DEPTH_W + col]`, clipped to `[DEPTH_MIN, DEPTH_MAX]`; no return within
//! `DEPTH_MAX` reads `DEPTH_MAX`. Constants from [`ramm_core::obs`]. Noise is separate:
//! [`add_depth_noise`].
//!
//! **What it sees.** Everything in its [`TagSet`] (default: all, the robot's own links and the
//! moving cylinder included) with the front-face rule of [`crate::geometry`]: a primitive that
//! contains the camera (the head's collision capsule) is not seen, the others are.
//!
//! **Speed.** Per image, each primitive is brought into the camera frame once (its camera-origin
//! in its local frame and the camera→local rotation), so a ray costs one 3×3 product and one
//! analytic test per candidate. The image is cut into `tile × tile` pixel tiles; a primitive is a
//! candidate for a tile unless it lies wholly outside one of the tile's four side planes (the
//! planes through the camera and the tile's pixel edges), tested exactly with its support extent
//! (tighter than a bounding sphere, same cost after per-edge precomputation). The culled and the
//! unculled ([`DepthCamera::render_unculled`]) paths share the per-ray code and give
//! bit-identical images: a hit's `t` does not depend on the candidate order or on `t_max`.

use glam::Mat3;
use ramm_core::obs::{DEPTH_H, DEPTH_LEN, DEPTH_MAX, DEPTH_MIN, DEPTH_W};

use crate::geometry::{Pose, Quat, Scene, Shape, Tag, TagSet, Vec3, cast_floor};

/// Amplitude of the additive uniform depth noise, metres: `U(−0.1, 0.1)` (the paper).
pub const DEPTH_NOISE: f32 = 0.1;

/// Default tile side in pixels. On the bench scene (`benches/benches/sim_sensors.rs`) 8 and 12
/// were within noise of each other and 16 was about 10% slower.
pub const DEFAULT_TILE: usize = 8;

/// Slack of the tile cull, metres: a primitive is dropped only when it is this far outside a
/// plane, which covers rounding many times over (pixel centres are half a pixel inside).
const CULL_MARGIN: f32 = 1e-3;

/// Pinhole intrinsics in pixels for the `DEPTH_W × DEPTH_H` image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x (columns).
    pub fx: f32,
    /// Focal length along y (rows).
    pub fy: f32,
    /// Principal point, columns (the image centre is `DEPTH_W / 2`).
    pub cx: f32,
    /// Principal point, rows.
    pub cy: f32,
}

impl Intrinsics {
    /// The authors' 87×58 head camera: fx = fy = 36, cx = 43.5, cy = 29 — the core's
    /// [`ramm_core::camera::Camera::HSR_HEAD`], the camera the policies are trained with and a
    /// real camera's image is reprojected into.
    pub const HSR_HEAD: Intrinsics = {
        let c = ramm_core::camera::Camera::HSR_HEAD;
        Intrinsics { fx: c.fx, fy: c.fy, cx: c.cx, cy: c.cy }
    };
}

/// The optical-frame pose of a camera at `position` looking along `forward`, with the top of the
/// image toward `up` (any vector not parallel to `forward`; usually world +z).
///
/// # Panics
/// If `forward` is zero or parallel to `up`.
pub fn optical_pose(position: Vec3, forward: Vec3, up: Vec3) -> Pose {
    let z = forward.normalize();
    let x = z.cross(up).try_normalize().expect("`forward` must not be parallel to `up`");
    let y = z.cross(x);
    Pose::new(position, Quat::from_mat3(&Mat3::from_cols(x, y, z)).normalize())
}

/// Adds `U(−amplitude, amplitude)` to every pixel (the paper's amplitude is [`DEPTH_NOISE`]).
/// `uniform01` must return samples of `U[0, 1)` (the env's per-env stream); one call per pixel,
/// in index order. The result is not re-clipped (IsaacLab adds observation noise after the
/// sensor's clipping).
pub fn add_depth_noise(out: &mut [f32], amplitude: f32, uniform01: &mut impl FnMut() -> f32) {
    for v in out {
        *v += amplitude * (2.0 * uniform01() - 1.0);
    }
}

/// The head depth sensor a student is trained with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CameraModel {
    /// The authors' simulated head camera ([`Intrinsics::HSR_HEAD`], 100.8° × 77.7°), every
    /// return valid.
    #[default]
    HsrHead,
    /// The HSR-B's head Xtion: its 60° × 47° field of view at 87×58
    /// ([`ramm_core::camera::Camera::XTION`] rescaled), no return nearer than 0.5 m or beyond
    /// 9.2 m, and 2 % of the pixels of every frame without a return (independent draws: a
    /// stand-in for the holes at edges and on dark or specular surfaces, not a measured model).
    Xtion,
}

impl CameraModel {
    /// The camera at the policy's 87×58.
    pub fn camera(self) -> ramm_core::camera::Camera {
        match self {
            CameraModel::HsrHead => ramm_core::camera::Camera::HSR_HEAD,
            CameraModel::Xtion => ramm_core::camera::Camera::XTION.at_policy_size(),
        }
    }
    /// Its intrinsics.
    pub fn intrinsics(self) -> Intrinsics {
        let c = self.camera();
        Intrinsics { fx: c.fx, fy: c.fy, cx: c.cx, cy: c.cy }
    }
    /// The range of valid readings (m), if the sensor has one.
    pub fn range(self) -> Option<(f32, f32)> {
        match self {
            CameraModel::HsrHead => None,
            CameraModel::Xtion => Some(ramm_core::camera::Camera::XTION_RANGE),
        }
    }
    /// Fraction of pixels dropped in every frame.
    pub fn dropout(self) -> f32 {
        match self {
            CameraModel::HsrHead => 0.0,
            CameraModel::Xtion => 0.02,
        }
    }
    /// Its name in manifests and configs.
    pub fn name(self) -> &'static str {
        match self {
            CameraModel::HsrHead => "hsr-head",
            CameraModel::Xtion => "xtion",
        }
    }
    /// The model of `name` ([`CameraModel::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        [CameraModel::HsrHead, CameraModel::Xtion].into_iter().find(|m| m.name() == name)
    }
}

/// The sensor's missing returns: a pixel whose reading lies outside `range`, or that a
/// draw of `U[0, 1)` below `dropout` drops, becomes [`DEPTH_MAX`] — how the control loop reads a
/// pixel without a return. `uniform01` is called once per pixel when `dropout > 0`, never
/// otherwise (a camera without dropout draws nothing).
pub fn drop_returns(
    out: &mut [f32],
    range: Option<(f32, f32)>,
    dropout: f32,
    uniform01: &mut impl FnMut() -> f32,
) {
    for v in out {
        let outside = range.is_some_and(|(lo, hi)| !(lo..=hi).contains(v));
        let dropped = dropout > 0.0 && uniform01() < dropout;
        if outside || dropped {
            *v = DEPTH_MAX;
        }
    }
}

/// A primitive prepared for one image.
#[derive(Clone, Copy, Debug)]
struct CamPrim {
    shape: Shape,
    /// The camera centre in the primitive's local frame.
    origin: Vec3,
    /// Optical-frame direction → local-frame direction.
    rot: Mat3,
    /// The primitive's centre in the optical frame.
    centre: Vec3,
}

/// A tile: pixel columns `c0..c1`, rows `r0..r1`, and the indices of its edge planes.
#[derive(Clone, Copy, Debug)]
struct Tile {
    c0: usize,
    c1: usize,
    r0: usize,
    r1: usize,
    tx: usize,
    ty: usize,
}

/// The depth camera: intrinsics, tag filter, precomputed rays and tiles, and per-image scratch
/// (allocated once; rendering allocates only when a scene outgrows every previous one).
#[derive(Clone, Debug)]
pub struct DepthCamera {
    intrinsics: Intrinsics,
    tags: TagSet,
    /// Unit ray directions in the optical frame, row-major; `dirs[i].z` is the z-depth per metre.
    dirs: Vec<Vec3>,
    tiles: Vec<Tile>,
    /// Inward unit normals of the planes through the camera and pixel columns `0, T, 2T, …, W`.
    col_planes: Vec<Vec3>,
    /// The same for rows `0, T, …, H`.
    row_planes: Vec<Vec3>,
    prims: Vec<CamPrim>,
    /// `[prim][edge] → (max n·p, max −n·p)` over the primitive, for columns and for rows.
    col_reach: Vec<(f32, f32)>,
    row_reach: Vec<(f32, f32)>,
    cand: Vec<u32>,
}

impl Default for DepthCamera {
    fn default() -> Self {
        DepthCamera::new(Intrinsics::HSR_HEAD, DEFAULT_TILE, TagSet::ALL)
    }
}

impl DepthCamera {
    /// A camera with the given intrinsics, cull tile side (pixels) and tag filter.
    ///
    /// # Panics
    /// If `tile` is 0.
    pub fn new(intrinsics: Intrinsics, tile: usize, tags: TagSet) -> Self {
        assert!(tile > 0, "tile side must be positive");
        let Intrinsics { fx, fy, cx, cy } = intrinsics;
        let mut dirs = Vec::with_capacity(DEPTH_LEN);
        for row in 0..DEPTH_H {
            for col in 0..DEPTH_W {
                let x = (col as f32 + 0.5 - cx) / fx;
                let y = (row as f32 + 0.5 - cy) / fy;
                dirs.push(Vec3::new(x, y, 1.0).normalize());
            }
        }
        let edges = |n: usize| -> Vec<usize> {
            let mut e: Vec<usize> = (0..n).step_by(tile).collect();
            e.push(n);
            e
        };
        let (cols, rows) = (edges(DEPTH_W), edges(DEPTH_H));
        let col_planes =
            cols.iter().map(|&c| Vec3::new(1.0, 0.0, -(c as f32 - cx) / fx).normalize()).collect();
        let row_planes =
            rows.iter().map(|&r| Vec3::new(0.0, 1.0, -(r as f32 - cy) / fy).normalize()).collect();
        let mut tiles = Vec::new();
        for ty in 0..rows.len() - 1 {
            for tx in 0..cols.len() - 1 {
                tiles.push(Tile {
                    c0: cols[tx],
                    c1: cols[tx + 1],
                    r0: rows[ty],
                    r1: rows[ty + 1],
                    tx,
                    ty,
                });
            }
        }
        DepthCamera {
            intrinsics,
            tags,
            dirs,
            tiles,
            col_planes,
            row_planes,
            prims: Vec::new(),
            col_reach: Vec::new(),
            row_reach: Vec::new(),
            cand: Vec::new(),
        }
    }

    /// The intrinsics.
    pub fn intrinsics(&self) -> Intrinsics {
        self.intrinsics
    }
    /// The tag filter.
    pub fn tags(&self) -> TagSet {
        self.tags
    }
    /// The unit ray direction of pixel `i = row * DEPTH_W + col` in the optical frame.
    pub fn ray_dir(&self, i: usize) -> Vec3 {
        self.dirs[i]
    }

    /// Brings the visible primitives into the camera frame.
    fn prepare(&mut self, scene: &Scene, cam: &Pose) {
        let r_cam = Mat3::from_quat(cam.rotation);
        let r_cam_t = r_cam.transpose();
        self.prims.clear();
        for p in &scene.prims {
            if !self.tags.contains(p.tag) {
                continue;
            }
            let inv = p.pose.rotation.conjugate();
            self.prims.push(CamPrim {
                shape: p.shape,
                origin: inv * (cam.translation - p.pose.translation),
                rot: Mat3::from_quat(inv) * r_cam,
                centre: r_cam_t * (p.pose.translation - cam.translation),
            });
        }
    }

    /// Renders the z-depth image of `scene` seen from the optical-frame pose `cam` into `out`
    /// (tile-culled; bit-identical to [`DepthCamera::render_unculled`]).
    pub fn render(&mut self, scene: &Scene, cam: &Pose, out: &mut [f32; DEPTH_LEN]) {
        self.prepare(scene, cam);
        let floor = self.floor(cam);
        let (ncol, nrow) = (self.col_planes.len(), self.row_planes.len());
        self.col_reach.clear();
        self.row_reach.clear();
        for p in &self.prims {
            let reach = |n: &Vec3| {
                let s = n.dot(p.centre);
                let e = p.shape.support_extent(p.rot * *n);
                (s + e, e - s)
            };
            self.col_reach.extend(self.col_planes.iter().map(reach));
            self.row_reach.extend(self.row_planes.iter().map(reach));
        }
        for tile in &self.tiles {
            self.cand.clear();
            for (i, _) in self.prims.iter().enumerate() {
                let (cl, cr) =
                    (self.col_reach[i * ncol + tile.tx], self.col_reach[i * ncol + tile.tx + 1]);
                let (rt, rb) =
                    (self.row_reach[i * nrow + tile.ty], self.row_reach[i * nrow + tile.ty + 1]);
                if cl.0 >= -CULL_MARGIN
                    && cr.1 >= -CULL_MARGIN
                    && rt.0 >= -CULL_MARGIN
                    && rb.1 >= -CULL_MARGIN
                {
                    self.cand.push(i as u32);
                }
            }
            for row in tile.r0..tile.r1 {
                for col in tile.c0..tile.c1 {
                    let i = row * DEPTH_W + col;
                    out[i] = trace(&self.prims, &self.cand, self.dirs[i], floor);
                }
            }
        }
    }

    /// [`DepthCamera::render`] without culling: every visible primitive for every pixel (the
    /// reference the culled path is tested against).
    pub fn render_unculled(&mut self, scene: &Scene, cam: &Pose, out: &mut [f32; DEPTH_LEN]) {
        self.prepare(scene, cam);
        let floor = self.floor(cam);
        self.cand.clear();
        self.cand.extend(0..self.prims.len() as u32);
        for (i, v) in out.iter_mut().enumerate() {
            *v = trace(&self.prims, &self.cand, self.dirs[i], floor);
        }
    }

    /// The floor term, when the floor is seen: the camera's height and the world-z row of the
    /// optical→world rotation (a ray's world `dir.z` is `row · d`).
    fn floor(&self, cam: &Pose) -> Option<(f32, Vec3)> {
        self.tags
            .contains(Tag::Floor)
            .then(|| (cam.translation.z, Mat3::from_quat(cam.rotation).row(2)))
    }
}

/// The clipped z-depth of one ray (`d` unit, optical frame) over the candidates and the floor.
#[inline]
fn trace(prims: &[CamPrim], cand: &[u32], d: Vec3, floor: Option<(f32, Vec3)>) -> f32 {
    // Returns farther than DEPTH_MAX along the axis read DEPTH_MAX: no need to find them.
    let mut best = DEPTH_MAX / d.z;
    let mut hit = false;
    if let Some((height, row)) = floor
        && let Some(t) =
            cast_floor(Vec3::new(0.0, 0.0, height), Vec3::new(0.0, 0.0, row.dot(d)), best)
    {
        best = t;
        hit = true;
    }
    for &i in cand {
        let p = &prims[i as usize];
        if let Some(t) = p.shape.cast_local_ray(p.origin, p.rot * d, best) {
            best = t;
            hit = true;
        }
    }
    if hit { (best * d.z).max(DEPTH_MIN).min(DEPTH_MAX) } else { DEPTH_MAX }
}
