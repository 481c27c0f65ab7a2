//! Overlap (intersection) tests between primitives, for robot-vs-world collision checks.
//!
//! [`overlaps`] culls by AABB, then dispatches on the pair of shapes. Closed shapes: touching
//! counts as overlapping (as in parry's `intersection_test`). Accuracy per pair:
//!
//! | pair | method | accuracy |
//! |---|---|---|
//! | sphere–any, capsule–capsule | point/segment distance to the shape's core | exact (f32 rounding) |
//! | capsule–cuboid | segment–box distance: convex piecewise quadratic, minimised piece by piece | exact |
//! | capsule–cylinder | segment–cylinder distance: convex in the segment parameter, golden-section search with a Lipschitz lower bound | conservative: may report overlap for gaps < 1 µm |
//! | cuboid–cuboid | separating-axis test, 15 axes | exact (parallel-edge ε adds ≤ 1 µm) |
//! | cylinder–cuboid, cylinder–cylinder with the cylinder axis parallel to a box axis / the other axis (tilt displacing the rim by ≤ 10 µm): e.g. vertical cylinders and yawed boxes | disc–rectangle (disc–disc) in the plane × interval along the axis | exact to 10 µm |
//! | other cylinder–cuboid, cylinder–cylinder | boolean GJK on support points | separated results are certified (a separating plane was found); undecided after 64 iterations reports overlap, so errors are conservative (only seen for gaps well under 1 mm) |
//!
//! [`distance`] gives the separation for pairs with a sphere or a capsule (exact or within 1 µm,
//! as above) and `None` for the others. Everything is deterministic: no hash maps, fixed
//! iteration orders and counts.

use glam::Mat3;

use super::{Pose, Primitive, Scene, Shape, TagSet, Vec3};

/// Tilt tolerance of the parallel-axis fast paths: the rim displacement `(h + r)·sin θ` in metres.
const PARALLEL_TOL: f32 = 1e-5;
/// Stopping width of the capsule–cylinder search, in metres of distance.
const SEARCH_TOL: f32 = 1e-6;
/// Iteration budget of the boolean GJK.
const GJK_ITERS: usize = 64;

/// Whether two primitives overlap (touching counts); AABB cull, then [`overlaps_narrow`].
pub fn overlaps(a: &Primitive, b: &Primitive) -> bool {
    a.aabb().overlaps(&b.aabb()) && overlaps_narrow(a, b)
}

/// Whether a primitive reaches the floor plane (its lowest point is at `z ≤ 0`; exact). The
/// robot's base cylinder always does: callers skip it.
pub fn overlaps_floor(a: &Primitive) -> bool {
    a.aabb().min.z <= 0.0
}

/// The pair in dispatch order: by shape rank, then (same rank) by centre, so that swapping the
/// arguments gives bit-identical answers.
fn ordered<'a>(a: &'a Primitive, b: &'a Primitive) -> (&'a Primitive, &'a Primitive) {
    let key = |p: &Primitive| {
        let t = p.pose.translation;
        (rank(&p.shape), t.x.to_bits(), t.y.to_bits(), t.z.to_bits())
    };
    if key(a) <= key(b) { (a, b) } else { (b, a) }
}

fn rank(s: &Shape) -> u8 {
    match s {
        Shape::Sphere { .. } => 0,
        Shape::Capsule { .. } => 1,
        Shape::Cylinder { .. } => 2,
        Shape::Cuboid { .. } => 3,
    }
}

/// The capsule's segment end points in the world frame.
fn capsule_segment(pose: &Pose, half_length: f32) -> (Vec3, Vec3) {
    let axis = pose.rotation * Vec3::new(0.0, 0.0, half_length);
    (pose.translation - axis, pose.translation + axis)
}

fn to_local(pose: &Pose, p: Vec3) -> Vec3 {
    pose.rotation.conjugate() * (p - pose.translation)
}

/// The narrow phase of [`overlaps`], without the AABB cull (for callers that cull themselves).
pub fn overlaps_narrow(a: &Primitive, b: &Primitive) -> bool {
    let (a, b) = ordered(a, b);
    match (a.shape, b.shape) {
        (Shape::Sphere { radius }, _) => {
            point_distance(&b.shape, to_local(&b.pose, a.pose.translation)) <= radius
        }
        (
            Shape::Capsule { radius: r1, half_length: h1 },
            Shape::Capsule { radius: r2, half_length: h2 },
        ) => {
            let (p1, q1) = capsule_segment(&a.pose, h1);
            let (p2, q2) = capsule_segment(&b.pose, h2);
            let r = r1 + r2;
            seg_seg_dist2(p1, q1, p2, q2) <= r * r
        }
        (Shape::Capsule { radius, half_length }, Shape::Cylinder { radius: rc, half_height }) => {
            let (p, q) = capsule_segment(&a.pose, half_length);
            let (p, q) = (to_local(&b.pose, p), to_local(&b.pose, q));
            let (upper, lower) = seg_cylinder_min(p, q, rc, half_height, Some(radius));
            upper <= radius || lower <= radius
        }
        (Shape::Capsule { radius, half_length }, Shape::Cuboid { half }) => {
            let (p, q) = capsule_segment(&a.pose, half_length);
            seg_box_dist2(to_local(&b.pose, p), to_local(&b.pose, q), half) <= radius * radius
        }
        (
            Shape::Cylinder { radius: ra, half_height: ha },
            Shape::Cylinder { radius: rb, half_height: hb },
        ) => {
            let rel = a.pose.inverse().mul(&b.pose);
            let ax = rel.rotation * Vec3::Z;
            if (hb + rb) * (ax.x * ax.x + ax.y * ax.y).sqrt() <= PARALLEL_TOL {
                let c = rel.translation;
                let r = ra + rb;
                c.x * c.x + c.y * c.y <= r * r && c.z.abs() <= ha + hb
            } else {
                gjk_overlap(a, b)
            }
        }
        (Shape::Cylinder { radius, half_height }, Shape::Cuboid { half }) => {
            let rel = b.pose.inverse().mul(&a.pose); // the cylinder in the box's frame
            let ax = rel.rotation * Vec3::Z;
            let k = if ax.x.abs() >= ax.y.abs() && ax.x.abs() >= ax.z.abs() {
                0
            } else if ax.y.abs() >= ax.z.abs() {
                1
            } else {
                2
            };
            let (i, j) = ((k + 1) % 3, (k + 2) % 3);
            let tilt = (ax[i] * ax[i] + ax[j] * ax[j]).sqrt();
            if (half_height + radius) * tilt <= PARALLEL_TOL {
                let c = rel.translation;
                let dx = (c[i].abs() - half[i]).max(0.0);
                let dy = (c[j].abs() - half[j]).max(0.0);
                c[k].abs() <= half[k] + half_height && dx * dx + dy * dy <= radius * radius
            } else {
                gjk_overlap(a, b)
            }
        }
        (Shape::Cuboid { half: ha }, Shape::Cuboid { half: hb }) => {
            box_box_overlap(ha, hb, &a.pose.inverse().mul(&b.pose))
        }
        // rank ordering leaves no other combination
        _ => unreachable!("pair ordered by rank"),
    }
}

/// Separation distance (0 when overlapping) for pairs where one primitive is a sphere or a
/// capsule; `None` for cylinder–cylinder, cylinder–cuboid and cuboid–cuboid. Capsule–cylinder is
/// an upper bound within 1 µm of the true distance; the others are exact.
pub fn distance(a: &Primitive, b: &Primitive) -> Option<f32> {
    let (a, b) = ordered(a, b);
    let d = match (a.shape, b.shape) {
        (Shape::Sphere { radius }, _) => {
            point_distance(&b.shape, to_local(&b.pose, a.pose.translation)) - radius
        }
        (
            Shape::Capsule { radius: r1, half_length: h1 },
            Shape::Capsule { radius: r2, half_length: h2 },
        ) => {
            let (p1, q1) = capsule_segment(&a.pose, h1);
            let (p2, q2) = capsule_segment(&b.pose, h2);
            seg_seg_dist2(p1, q1, p2, q2).sqrt() - r1 - r2
        }
        (Shape::Capsule { radius, half_length }, Shape::Cylinder { radius: rc, half_height }) => {
            let (p, q) = capsule_segment(&a.pose, half_length);
            let (p, q) = (to_local(&b.pose, p), to_local(&b.pose, q));
            seg_cylinder_min(p, q, rc, half_height, None).0 - radius
        }
        (Shape::Capsule { radius, half_length }, Shape::Cuboid { half }) => {
            let (p, q) = capsule_segment(&a.pose, half_length);
            seg_box_dist2(to_local(&b.pose, p), to_local(&b.pose, q), half).sqrt() - radius
        }
        _ => return None,
    };
    Some(d.max(0.0))
}

impl Scene {
    /// The index of the first primitive (in order) with a tag in `tags` that overlaps `prim`
    /// (the floor is not included: see [`overlaps_floor`]).
    pub fn first_overlap(&self, prim: &Primitive, tags: TagSet) -> Option<usize> {
        let bb = prim.aabb();
        self.prims.iter().position(|p| {
            tags.contains(p.tag) && bb.overlaps(&p.aabb()) && overlaps_narrow(prim, p)
        })
    }
}

/// Distance from a local-frame point to a shape (0 inside).
pub(crate) fn point_distance(shape: &Shape, p: Vec3) -> f32 {
    match *shape {
        Shape::Sphere { radius } => (p.length() - radius).max(0.0),
        Shape::Capsule { radius, half_length } => {
            let q = Vec3::new(0.0, 0.0, p.z.max(-half_length).min(half_length));
            ((p - q).length() - radius).max(0.0)
        }
        Shape::Cylinder { radius, half_height } => {
            point_cylinder_dist2(p, radius, half_height).sqrt()
        }
        Shape::Cuboid { half } => point_box_dist2(p, half).sqrt(),
    }
}

fn point_box_dist2(p: Vec3, half: Vec3) -> f32 {
    let d = (p.abs() - half).max(Vec3::ZERO);
    d.dot(d)
}

fn point_cylinder_dist2(p: Vec3, radius: f32, half_height: f32) -> f32 {
    let dr = ((p.x * p.x + p.y * p.y).sqrt() - radius).max(0.0);
    let dz = (p.z.abs() - half_height).max(0.0);
    dr * dr + dz * dz
}

/// Squared distance between segments `[p1, q1]` and `[p2, q2]` (Ericson, *Real-Time Collision
/// Detection*, §5.1.9).
fn seg_seg_dist2(p1: Vec3, q1: Vec3, p2: Vec3, q2: Vec3) -> f32 {
    const EPS: f32 = 1e-12;
    let clamp01 = |x: f32| x.max(0.0).min(1.0);
    let (d1, d2, r) = (q1 - p1, q2 - p2, p1 - p2);
    let (a, e, f) = (d1.dot(d1), d2.dot(d2), d2.dot(r));
    let (s, t);
    if a <= EPS && e <= EPS {
        return r.dot(r);
    }
    if a <= EPS {
        s = 0.0;
        t = clamp01(f / e);
    } else {
        let c = d1.dot(r);
        if e <= EPS {
            t = 0.0;
            s = clamp01(-c / a);
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            let s0 = if denom > 0.0 { clamp01((b * f - c * e) / denom) } else { 0.0 };
            let t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t = 0.0;
                s = clamp01(-c / a);
            } else if t0 > 1.0 {
                t = 1.0;
                s = clamp01((b - c) / a);
            } else {
                t = t0;
                s = s0;
            }
        }
    }
    let d = (p1 + d1 * s) - (p2 + d2 * t);
    d.dot(d)
}

/// Exact squared distance from segment `[a, b]` to the box `|p_i| ≤ half_i` (local frame).
///
/// Along the segment `p(s) = a + s·e` the squared distance is `Σ_i max(|p_i(s)| − h_i, 0)²`:
/// convex and quadratic between the (at most 6) parameters where a coordinate crosses `±h_i`.
/// Each piece's active terms are read at its midpoint and its clamped stationary point is
/// evaluated; the smallest value is the minimum.
fn seg_box_dist2(a: Vec3, b: Vec3, half: Vec3) -> f32 {
    let e = b - a;
    let mut cuts = [0.0f32; 8];
    cuts[1] = 1.0;
    let mut n = 2;
    for i in 0..3 {
        if e[i] != 0.0 {
            for bound in [half[i], -half[i]] {
                let s = (bound - a[i]) / e[i];
                if s > 0.0 && s < 1.0 {
                    cuts[n] = s;
                    n += 1;
                }
            }
        }
    }
    let cuts = &mut cuts[..n];
    // Insertion sort: n ≤ 8, deterministic.
    for i in 1..cuts.len() {
        let mut j = i;
        while j > 0 && cuts[j - 1] > cuts[j] {
            cuts.swap(j - 1, j);
            j -= 1;
        }
    }
    let mut best = point_box_dist2(a, half).min(point_box_dist2(b, half));
    for w in cuts.windows(2) {
        let (lo, hi) = (w[0], w[1]);
        if hi <= lo {
            continue;
        }
        let mid = a + e * (0.5 * (lo + hi));
        let (mut qa, mut qb) = (0.0f32, 0.0f32);
        for i in 0..3 {
            let off = if mid[i] > half[i] {
                a[i] - half[i]
            } else if mid[i] < -half[i] {
                a[i] + half[i]
            } else {
                continue;
            };
            qa += e[i] * e[i];
            qb += e[i] * off;
        }
        let s = if qa > 0.0 { (-qb / qa).max(lo).min(hi) } else { 0.5 * (lo + hi) };
        best = best.min(point_box_dist2(a + e * s, half));
        if best == 0.0 {
            break;
        }
    }
    best
}

/// Bounds `(upper, lower)` on the distance from segment `[a, b]` to the local z-cylinder.
///
/// The distance along the segment is convex and `|b − a|`-Lipschitz in the parameter, so a
/// golden-section search keeps a minimiser in its bracket and `min(f1, f2) − L·width` is a lower
/// bound. Stops as soon as the comparison with `thresh` (if any) is decided, or when
/// `L·width ≤` [`SEARCH_TOL`].
fn seg_cylinder_min(
    a: Vec3,
    b: Vec3,
    radius: f32,
    half_height: f32,
    thresh: Option<f32>,
) -> (f32, f32) {
    let tol = SEARCH_TOL;
    let below = |v: f32| thresh.is_some_and(|t| v <= t);
    let above = |v: f32| thresh.is_some_and(|t| v > t);
    const PHI: f32 = 0.618_034;
    let e = b - a;
    let lip = e.length();
    let f = |s: f32| point_cylinder_dist2(a + e * s, radius, half_height).sqrt();
    let mut best = f(0.0).min(f(1.0));
    if below(best) || lip <= tol {
        return (best, best - lip);
    }
    let (mut lo, mut hi) = (0.0f32, 1.0f32);
    let (mut x1, mut x2) = (1.0 - PHI, PHI);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..60 {
        best = best.min(f1).min(f2);
        let lower = f1.min(f2) - lip * (hi - lo);
        if below(best) || above(lower) || lip * (hi - lo) <= tol {
            return (best, lower.min(best));
        }
        if f1 <= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - PHI * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + PHI * (hi - lo);
            f2 = f(x2);
        }
    }
    best = best.min(f1).min(f2);
    (best, (f1.min(f2) - lip * (hi - lo)).min(best))
}

/// Separating-axis test of two boxes; `rel` is box B's pose in box A's frame (Ericson §4.4.1).
fn box_box_overlap(a: Vec3, b: Vec3, rel: &Pose) -> bool {
    const EPS: f32 = 1e-6;
    let m = Mat3::from_quat(rel.rotation);
    // r[i][j] = A_i · B_j: component i of B's axis j.
    let r = [
        [m.x_axis.x, m.y_axis.x, m.z_axis.x],
        [m.x_axis.y, m.y_axis.y, m.z_axis.y],
        [m.x_axis.z, m.y_axis.z, m.z_axis.z],
    ];
    let mut ar = [[0.0f32; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            ar[i][j] = r[i][j].abs() + EPS;
        }
    }
    let t = rel.translation;
    for i in 0..3 {
        let rb = b[0] * ar[i][0] + b[1] * ar[i][1] + b[2] * ar[i][2];
        if t[i].abs() > a[i] + rb {
            return false;
        }
    }
    for j in 0..3 {
        let ra = a[0] * ar[0][j] + a[1] * ar[1][j] + a[2] * ar[2][j];
        let tj = t[0] * r[0][j] + t[1] * r[1][j] + t[2] * r[2][j];
        if tj.abs() > ra + b[j] {
            return false;
        }
    }
    for i in 0..3 {
        let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
        for j in 0..3 {
            let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
            let ra = a[i1] * ar[i2][j] + a[i2] * ar[i1][j];
            let rb = b[j1] * ar[i][j2] + b[j2] * ar[i][j1];
            if (t[i2] * r[i1][j] - t[i1] * r[i2][j]).abs() > ra + rb {
                return false;
            }
        }
    }
    true
}

/// Boolean GJK on the Minkowski difference `A − B`, in A's frame. `false` only with a
/// separating direction in hand; undecided after [`GJK_ITERS`] iterations reports `true`.
fn gjk_overlap(a: &Primitive, b: &Primitive) -> bool {
    let rel = a.pose.inverse().mul(&b.pose);
    let inv_rot = rel.rotation.conjugate();
    let support = |d: Vec3| -> Vec3 {
        let pa = a.shape.support_point(d);
        let pb = rel.transform_point(b.shape.support_point(inv_rot * -d));
        pa - pb
    };
    let unit = |v: Vec3| v.normalize_or_zero();

    let mut dir = unit(-rel.translation);
    if dir == Vec3::ZERO {
        return true; // coincident centres: both shapes contain their centre
    }
    let mut c = support(dir);
    dir = unit(-c);
    if dir == Vec3::ZERO {
        return true;
    }
    let mut b_ = support(dir);
    if b_.dot(dir) < 0.0 {
        return false;
    }
    let cb = c - b_;
    dir = unit(cb.cross(-b_).cross(cb));
    if dir == Vec3::ZERO {
        // The origin is on the line through b and c: any normal of it will do.
        dir = unit(cb.cross(Vec3::X));
        if dir == Vec3::ZERO {
            dir = unit(cb.cross(Vec3::Z));
        }
        if dir == Vec3::ZERO {
            return true;
        }
    }
    let mut d_ = Vec3::ZERO;
    let mut dim = 2;
    for _ in 0..GJK_ITERS {
        let a_ = support(dir);
        if a_.dot(dir) < 0.0 {
            return false;
        }
        let ao = -a_;
        if dim == 2 {
            // Triangle a, b, c.
            let (ab, ac) = (b_ - a_, c - a_);
            let n = ab.cross(ac);
            if ab.cross(n).dot(ao) > 0.0 {
                c = a_;
                dir = ab.cross(ao).cross(ab);
            } else if n.cross(ac).dot(ao) > 0.0 {
                b_ = a_;
                dir = ac.cross(ao).cross(ac);
            } else if n.dot(ao) > 0.0 {
                d_ = c;
                c = b_;
                b_ = a_;
                dim = 3;
                dir = n;
            } else {
                d_ = b_;
                b_ = a_;
                dim = 3;
                dir = -n;
            }
        } else {
            // Tetrahedron with apex a and base b, c, d.
            let (ab, ac, ad) = (b_ - a_, c - a_, d_ - a_);
            let abc = ab.cross(ac);
            let acd = ac.cross(ad);
            let adb = ad.cross(ab);
            if abc.dot(ao) > 0.0 {
                d_ = c;
                c = b_;
                b_ = a_;
                dir = abc;
            } else if acd.dot(ao) > 0.0 {
                b_ = a_;
                dir = acd;
            } else if adb.dot(ao) > 0.0 {
                c = d_;
                d_ = b_;
                b_ = a_;
                dir = adb;
            } else {
                return true;
            }
        }
        dir = unit(dir);
        if dir == Vec3::ZERO {
            return true; // the origin is on the current simplex: touching
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Quat, Tag};

    /// The GJK fallback agrees with the closed-form parallel-axis paths wherever the closed form
    /// is unambiguous by 0.1 mm (its answer does not change when the radius moves by ±0.1 mm).
    #[test]
    fn gjk_agrees_with_closed_forms() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut u = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        let (mut decided, mut hits) = (0, 0);
        for i in 0..4000 {
            let cyl = |r: f32, u: &mut dyn FnMut() -> f32| Primitive {
                pose: Pose::new(
                    Vec3::new(u() - 0.5, u() - 0.5, u() - 0.5),
                    Quat::from_rotation_z(6.0 * u()),
                ),
                shape: Shape::Cylinder { radius: r, half_height: 0.05 + 0.4 * u() },
                tag: Tag::Robot,
            };
            let r = 0.05 + 0.3 * u();
            let a = cyl(r, &mut u);
            let b = if i % 2 == 0 {
                cyl(0.05 + 0.3 * u(), &mut u)
            } else {
                Primitive {
                    pose: Pose::new(
                        Vec3::new(u() - 0.5, u() - 0.5, u() - 0.5),
                        Quat::from_rotation_z(6.0 * u()),
                    ),
                    shape: Shape::Cuboid {
                        half: Vec3::new(0.05 + 0.3 * u(), 0.05 + 0.3 * u(), 0.05 + 0.3 * u()),
                    },
                    tag: Tag::Wall,
                }
            };
            let with_r = |r: f32| Primitive {
                shape: Shape::Cylinder {
                    radius: r,
                    half_height: match a.shape {
                        Shape::Cylinder { half_height, .. } => half_height,
                        _ => unreachable!(),
                    },
                },
                ..a
            };
            let exact = overlaps_narrow(&a, &b);
            if overlaps_narrow(&with_r(r - 1e-4), &b) != overlaps_narrow(&with_r(r + 1e-4), &b) {
                continue;
            }
            assert_eq!(gjk_overlap(&a, &b), exact, "{a:?} {b:?}");
            decided += 1;
            hits += exact as usize;
        }
        assert!(decided > 3900 && hits > 1000 && decided - hits > 1000, "{decided} {hits}");
    }
}
