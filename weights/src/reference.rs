//! The reference input sequence of the golden traces: a deterministic stand-in for a recorded
//! navigation episode (there is no recording before the simulator exists), with an episode reset
//! in the middle.
//!
//! Proprioception moves smoothly within plausible HSR ranges; the depth image is a tilted floor
//! plane with a moving box-shaped obstacle and a few invalid pixels, refreshed every third step
//! (10 Hz depth under 30 Hz control) — so it exercises sanitisation and the held frame.

use ramm_core::control::{BetaRule, ControlConfig, SensorFrame};
use ramm_core::obs::{self, DEPTH_H, DEPTH_LEN, DEPTH_W};
use ramm_core::time::{Instant, PERIOD_30HZ};

/// Steps in the golden trace.
pub const STEPS: usize = 12;
/// Steps at which the episode (and the recurrent state) starts anew.
pub const RESETS: [usize; 2] = [0, 7];
/// β at each step (a live input; changes mid-episode).
pub const BETA: [f32; STEPS] = [0.0, 0.0, 0.5, 0.5, 1.0, 1.0, -1.0, -0.5, -0.5, 0.25, 0.25, 0.25];

/// Whether `step` starts an episode.
pub fn is_reset(step: usize) -> bool {
    RESETS.contains(&step)
}

/// The robot state, task and β at `step` as the control loop receives them.
pub fn frame(step: usize) -> (obs::RobotState, obs::TaskInput) {
    let t = step as f32;
    let s = libm::sinf(0.3 * t);
    let c = libm::cosf(0.3 * t);
    let robot = obs::RobotState {
        base_pose: [0.05 * t, 0.02 * t, 0.0, c, 0.0, 0.0, s],
        base_vel: [0.2 * c, 0.1 * s, 0.0, 0.0, 0.0, 0.05],
        joint_pos: [0.3 + 0.01 * s, -1.57 + 0.02 * c, 0.0, 0.1 * s, 0.0],
        joint_vel: [0.01 * c, -0.02 * s, 0.0, 0.03 * c, 0.0],
        ee_pose: [0.16 + 0.01 * t, 0.08, 0.83 - 0.005 * t, 1.0, 0.0, 0.0, 0.0],
    };
    let task = obs::TaskInput::Navigation { ee_target: [1.2, -0.4, 0.6] };
    (robot, task)
}

/// Control ticks per depth frame (the camera's 10 Hz against the loop's 30 Hz).
const DEPTH_EVERY: usize = ramm_core::obs::DEPTH_EVERY_TICKS as usize;

/// The depth frame at `step` (it changes every
/// [`DEPTH_EVERY_TICKS`](ramm_core::obs::DEPTH_EVERY_TICKS)th step).
pub fn depth(step: usize, out: &mut [f32]) {
    let k = (step / DEPTH_EVERY) as f32;
    for (i, d) in out.iter_mut().take(DEPTH_LEN).enumerate() {
        let (row, col) = ((i / DEPTH_W) as f32, (i % DEPTH_W) as f32);
        // Floor seen 30° down: nearer towards the bottom rows.
        let floor = 1.0 + 4.0 * (1.0 - row / DEPTH_H as f32);
        let in_box = (col - 30.0 - 4.0 * k).abs() < 8.0 && row < 40.0;
        *d = if in_box { 1.2 - 0.05 * k } else { floor };
    }
    // A few invalid pixels, as real depth sensors give.
    for (j, bad) in [f32::NAN, f32::INFINITY, 0.0, 42.0].into_iter().enumerate() {
        if let Some(d) = out.get_mut(17 + 613 * j + step) {
            *d = bad;
        }
    }
}

/// Control-loop time of `step` (30 Hz).
pub fn now(step: usize) -> Instant {
    Instant::ZERO + PERIOD_30HZ.saturating_mul(step as u64)
}

/// Capture time of the depth frame in use at `step` (a new frame every
/// [`DEPTH_EVERY_TICKS`](ramm_core::obs::DEPTH_EVERY_TICKS)th step).
pub fn depth_stamp(step: usize) -> Instant {
    now(step - step % DEPTH_EVERY)
}

/// The sensor frame of `step`; `depth` must hold the output of [`depth`] for `step`.
pub fn sensor_frame(step: usize, depth: &[f32]) -> SensorFrame<'_> {
    let (robot, task) = frame(step);
    SensorFrame {
        proprio_stamp: now(step),
        robot,
        task,
        depth_stamp: depth_stamp(step),
        depth,
        episode_start: is_reset(step),
    }
}

/// The control configuration the golden traces use (Wang, trained β ∈ [−1, 1]).
/// The deployed configuration with the free β rule: the reference β sequence jumps (1 → −1
/// between two ticks) to exercise clamping and the observation's β slot at every step; the rate
/// rule of the deployed configuration has tests of its own (`core/tests/control.rs`).
pub const CONFIG: ControlConfig =
    ControlConfig { beta_rule: BetaRule::Free, ..ControlConfig::hsr((-1.0, 1.0), 0.0) };

/// Writes the golden-trace line of one tick: the raw action, the bounded twist and arm targets as
/// f32 bit patterns in hex, and the mode. Host tests and the firmware both print with this, so
/// their outputs compare as text.
///
/// ```text
/// step 3 action 3d0f5c29 … twist 00000000 … arm 3e99999a … mode policy
/// ```
///
/// # Errors
/// Whatever `out` returns.
pub fn write_golden_line(
    step: usize,
    cmd: &ramm_core::control::Command,
    actions: usize,
    out: &mut impl core::fmt::Write,
) -> core::fmt::Result {
    write!(out, "step {step} action")?;
    for a in cmd.raw_action.iter().take(actions) {
        write!(out, " {:08x}", a.to_bits())?;
    }
    out.write_str(" twist")?;
    for v in cmd.setpoint.base_twist {
        write!(out, " {:08x}", v.to_bits())?;
    }
    out.write_str(" arm")?;
    for v in cmd.setpoint.arm_targets {
        write!(out, " {:08x}", v.to_bits())?;
    }
    match cmd.mode {
        ramm_core::control::Mode::Policy => out.write_str(" mode policy"),
        ramm_core::control::Mode::Safe(r) => write!(out, " mode safe:{r:?}"),
    }
}

/// The synthetic observations of the constant-time evidence (`scripts/constant-time.sh` on the
/// host through `ramm bench ir`, the `constant-time` firmware under QEMU, the board's start-up
/// profile), written into `obs`: input 0 reference values (1 + (i mod 7)/10), 1 zeros, 2 ±1e30,
/// 4 NaN, and any other number xorshift random values in [−128, 128). (Input 5, a recorded
/// episode, is a file each caller reads.)
pub fn adversarial_observation(input: u32, obs: &mut [f32]) {
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    for (i, o) in obs.iter_mut().enumerate() {
        *o = match input {
            0 => 1.0 + (i % 7) as f32 * 0.1,
            1 => 0.0,
            2 if i.is_multiple_of(2) => 1e30,
            2 => -1e30,
            4 => f32::NAN,
            _ => {
                rng ^= rng << 13;
                rng ^= rng >> 7;
                rng ^= rng << 17;
                (rng >> 40) as f32 / 65_536.0 - 128.0
            }
        };
    }
}
