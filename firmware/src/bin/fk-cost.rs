//! `fk-cost`: what nalgebra would cost the onboard arm kinematics, measured on the Cortex-M.
//!
//! The HAL computes the end-effector pose from the joint angles with a hand-written quaternion
//! chain (`ramm_hal::kinematics::ee_pose`). This binary runs that function and the same chain
//! written with nalgebra's `Isometry3` / `UnitQuaternion` (no_std, libm) over a sweep of joint
//! angles, and prints over semihosting, per implementation, the instructions per call (QEMU
//! `-icount shift=0` + SysTick, see `ramm_firmware::icount`, over 16 calls per point: min, max
//! and mean over the sweep) and, between the two, the largest difference of any output component, in units of
//! f32 epsilon and in bits equal. `scripts/fk-cost.sh` builds it (feature `fk-compare`, so the
//! other binaries never link nalgebra), runs it on the M4F and the M7 and reports the code size
//! of both functions from the ELF's symbols.
#![no_std]
#![no_main]

use cortex_m_semihosting::{debug, hprintln};
use mps2_pac as _;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use panic_semihosting as _;
use ramm_firmware::icount::{self, Counter};

#[cortex_m_rt::exception]
fn SysTick() {
    icount::on_wrap();
}

/// The HAL's chain (lift, flex, roll, wrist flex, wrist roll → `[x, y, z, qw, qx, qy, qz]`,
/// `qw ≥ 0`) in nalgebra, with the URDF origins `ramm_hal::kinematics` uses.
#[inline(never)]
fn ee_pose_nalgebra(q: &[f32; 5]) -> [f32; 7] {
    let [lift, flex, roll, wrist_flex, wrist_roll] = *q;
    let (y, z) = (Vector3::y_axis(), Vector3::z_axis());
    let link = |t: [f32; 3], r: UnitQuaternion<f32>| {
        Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), r)
    };
    let none = UnitQuaternion::identity();
    // hand_palm_joint rpy (0, 0, π): the quaternion (w, x, y, z) = (0, 0, 0, 1) exactly.
    let palm = UnitQuaternion::new_unchecked(Quaternion::new(0.0, 0.0, 0.0, 1.0));
    let p = link([0.0, 0.0, 0.340 + lift], none)
        * link([0.141, 0.078, 0.0], UnitQuaternion::from_axis_angle(&y, -flex))
        * link([0.005, 0.0, 0.345], UnitQuaternion::from_axis_angle(&z, roll))
        * link([0.0; 3], UnitQuaternion::from_axis_angle(&y, -wrist_flex))
        * link([0.0; 3], UnitQuaternion::from_axis_angle(&z, wrist_roll))
        * link([0.012, 0.0, 0.1405], palm)
        * link([0.0, 0.0, 0.065], none);
    let mut r = p.rotation;
    r.renormalize(); // as the HAL does: divide by the norm
    let c = r.quaternion().coords; // (x, y, z, w)
    let sign = if c[3] < 0.0 { -1.0 } else { 1.0 };
    let t = p.translation.vector;
    [t[0], t[1], t[2], sign * c[3], sign * c[0], sign * c[1], sign * c[2]]
}

#[inline(never)]
fn ee_pose_hal(q: &[f32; 5]) -> [f32; 7] {
    ramm_hal::kinematics::ee_pose(q)
}

/// Joint angles of sweep point `i` of `n`: every joint over its range, out of phase.
fn joints(i: u32, n: u32) -> [f32; 5] {
    let s = i as f32 / n as f32;
    [0.69 * s, -2.6 * s, 6.2 * s - 3.1, 3.3 * (1.0 - s) - 1.9, 6.2 * (s * 7.0 % 1.0) - 3.1]
}

struct Stats {
    min: u64,
    max: u64,
    sum: u64,
}

impl Stats {
    fn add(&mut self, n: u64) {
        (self.min, self.max, self.sum) = (self.min.min(n), self.max.max(n), self.sum + n);
    }
}

const POINTS: u32 = 256;
/// Calls per measurement: one SysTick count is 40 instructions, so 16 calls resolve 2.5.
const REPEATS: u32 = 16;

/// `f` called [`REPEATS`] times; the last result.
fn repeat(f: impl Fn() -> [f32; 7]) -> [f32; 7] {
    let mut r = f();
    for _ in 1..REPEATS {
        r = core::hint::black_box(f());
    }
    r
}

#[cortex_m_rt::entry]
fn main() -> ! {
    let Some(cp) = cortex_m::Peripherals::take() else {
        debug::exit(debug::EXIT_FAILURE);
        loop {}
    };
    let counter = Counter::start(cp.SYST);
    let (mut hal, mut na) =
        (Stats { min: u64::MAX, max: 0, sum: 0 }, Stats { min: u64::MAX, max: 0, sum: 0 });
    let (mut worst_ulps, mut equal, mut worst_abs) = (0u32, 0u32, 0.0f32);
    for i in 0..POINTS {
        let q = core::hint::black_box(joints(i, POINTS));
        let (a, n_hal) = counter.measure(|| repeat(|| ee_pose_hal(core::hint::black_box(&q))));
        let (b, n_na) = counter.measure(|| repeat(|| ee_pose_nalgebra(core::hint::black_box(&q))));
        hal.add(n_hal / u64::from(REPEATS));
        na.add(n_na / u64::from(REPEATS));
        for (x, y) in a.iter().zip(&b) {
            let ulps = (x.to_bits() as i32).wrapping_sub(y.to_bits() as i32).unsigned_abs();
            worst_ulps = worst_ulps.max(if x.signum() == y.signum() { ulps } else { u32::MAX });
            worst_abs = worst_abs.max((x - y).abs());
            equal += u32::from(x.to_bits() == y.to_bits());
        }
    }
    let mean = |s: &Stats| s.sum / u64::from(POINTS);
    hprintln!("fk-cost: {} joint configurations", POINTS);
    hprintln!(
        "fk-cost: hal      instructions per call {} .. {} (mean {})",
        hal.min,
        hal.max,
        mean(&hal)
    );
    hprintln!(
        "fk-cost: nalgebra instructions per call {} .. {} (mean {})",
        na.min,
        na.max,
        mean(&na)
    );
    hprintln!(
        "fk-cost: outputs bit-equal {} of {}; largest difference {} (abs), {} ulp",
        equal,
        POINTS * 7,
        worst_abs,
        worst_ulps
    );
    debug::exit(debug::EXIT_SUCCESS);
    loop {
        cortex_m::asm::wfi();
    }
}
