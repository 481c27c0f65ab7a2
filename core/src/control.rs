//! The 30 Hz control step: sensor frame + β in, bounded command out.
//!
//! [`ControlLoop::tick`] is pure in time — `now` is an input, nothing reads a clock — so the same
//! code runs in an RTIC task on the robot, in the HAL's real-time runner and in simulated time.
//! Each tick:
//!
//! 1. **Schedule.** Ticks are expected every [`ControlConfig::period`]; a tick that arrives a
//!    whole period or more after its deadline counts the missed ticks as overruns, and the next
//!    deadline advances by whole periods (`next += k·period`), so the schedule never drifts —
//!    the overrun rule of [`crate::time::Schedule`], which the loop drives as an observer.
//! 2. **Episode start.** `frame.episode_start` resets the LSTM state and the rate limiters.
//! 3. **β.** NaN β keeps the last valid β (initially the neutral β of the manifest's distortion);
//!    β outside the trained range is clamped to it; then [`ControlConfig::beta_rule`] decides
//!    how fast it may change within an episode ([`BetaRule`]: free, rate-limited, or only at an
//!    episode start). Each adjustment is flagged in the command and counted.
//! 4. **Validity → safe command.** Any of these gives the safe command (zero twist, arm held at
//!    the last joint positions that passed the proprioception rules below, gripper held) and is
//!    counted, with its
//!    [`SafeReason`]:
//!    - the clock: a tick earlier than the previous one (the schedule re-anchors there);
//!    - proprioception older than [`ControlConfig::max_proprio_age`] or stamped in the
//!      future; a non-finite proprioceptive or task value;
//!    - implausible proprioception, against the previous accepted sample: the base moved
//!      farther than [`Plausibility::max_base_speed`] allows in the time between the samples
//!      (plus [`Plausibility::base_jump_m`]), a joint moved faster than 1.5× its velocity limit
//!      (plus [`Plausibility::joint_jump`]), or a joint reads outside its limits by more than
//!      [`Plausibility::joint_margin`];
//!    - a depth frame older than [`ControlConfig::max_depth_age`] or stamped in the future;
//!      a depth buffer of the wrong size;
//!    - a **blind** camera: at least [`Plausibility::blind_fraction`] of the pixels give no
//!      usable return (NaN, ±∞, ≤ 0, or nearer than [`Plausibility::near_m`]: unplugged,
//!      covered or saturated);
//!    - a **frozen** camera: the same image (by a hash of its bits) for longer than
//!      [`ControlConfig::max_depth_age`] since it was first captured, whatever its newer
//!      stamps say — a re-stamped unchanged frame is as stale as its first capture (a real
//!      sensor's noise makes consecutive frames differ);
//!    - the policy's raw action is non-finite or larger than [`Plausibility::max_raw_action`]
//!      (corrupt but loadable weights).
//!
//!    The LSTM is not stepped on a safe tick (on an action fault it has been; its output is
//!    discarded). Every rule is re-checked on every tick: the policy resumes on the first tick
//!    whose inputs pass.
//! 5. **Depth.** Pixels are sanitised into the loop's own observation buffer: NaN (no return) →
//!    [`DEPTH_MAX`], ±∞ and out-of-range values clamped to `[DEPTH_MIN, DEPTH_MAX]`, and counted.
//!    Depth arrives at 10 Hz; between frames the caller passes the last frame again (its stamp
//!    tells the age).
//! 6. **Policy and post-processing.** The observation is assembled with
//!    [`obs::write_student_proprio`] (the simulator uses the same function), the policy steps,
//!    and [`Postprocessor`] bounds the result.

use crate::action::{ActionLimits, Gripper, Postprocessor, Setpoint};
use crate::obs::{self, DEPTH_LEN, DEPTH_MAX, DEPTH_MIN, PICK_ACTIONS, RobotState, TaskInput};
use crate::policy::{Policy, PolicyError};
use crate::time::{Duration, Instant, PERIOD_30HZ, Schedule};

/// Tunables of the control loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlConfig {
    /// Control period.
    pub period: Duration,
    /// Oldest acceptable proprioception.
    pub max_proprio_age: Duration,
    /// Oldest acceptable depth frame (depth runs at 10 Hz: 100 ms between frames).
    pub max_depth_age: Duration,
    /// Trained β range (from the weights manifest); β is clamped into it.
    pub beta_range: (f32, f32),
    /// β used until the first valid β arrives.
    pub beta_default: f32,
    /// How β may change within an episode.
    pub beta_rule: BetaRule,
    /// Kinematic limits for post-processing (also the joint limits the plausibility rules use).
    pub limits: ActionLimits,
    /// Sensor and action plausibility thresholds.
    pub plausibility: Plausibility,
}

/// How the β the policy sees may follow the requested β within an episode (an episode start,
/// and the loop's first tick, always take the requested β at once).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BetaRule {
    /// Every tick takes the requested β.
    Free,
    /// β moves towards the requested value by at most this much per second.
    RateLimited(f32),
    /// β changes only at an episode start; requests in between wait for the next one.
    EpisodeStart,
}

impl BetaRule {
    /// The rule of [`ControlConfig::hsr`]: at most 1 per second, so the full Wang range takes
    /// 2 s. Chosen by experiment (`docs/results/beta-rule.md`): a β
    /// flapping between −1 and +1 every tick raised the commanded twist's change per tick by
    /// 13–22 % under the free rule and left it at the constant-β level under this one, while a
    /// switch still takes effect within 2 s (the episode-start rule ignores it for the rest of
    /// the episode).
    pub const HSR: Self = BetaRule::RateLimited(1.0);
}

/// Thresholds of the plausibility rules (module docs, step 4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plausibility {
    /// Fastest believable base speed between two odometry samples (m/s).
    pub max_base_speed: f32,
    /// Base position change allowed on top of `max_base_speed × Δt` (odometry noise), m.
    pub base_jump_m: f32,
    /// Joint change allowed on top of 1.5 × the velocity limit × Δt (encoder noise), m or rad.
    pub joint_jump: f32,
    /// How far outside its limits a joint may read (noise at a limit), m or rad.
    pub joint_margin: f32,
    /// Fraction of pixels without a usable return that makes the camera blind.
    pub blind_fraction: f32,
    /// Pixels nearer than this (m) count as no usable return.
    pub near_m: f32,
    /// Largest believable raw action (trained policies stay within a few units).
    pub max_raw_action: f32,
}

impl Plausibility {
    /// The HSR's: base 1 m/s (its commands reach 0.71 m/s) + 5 cm, joints + 0.05 and a 0.03
    /// margin (3× the simulator's proprioceptive noise), blind at 95 % of the pixels without a
    /// return or nearer than 0.2 m (DEPTH_MIN plus the camera's ±0.1 m noise), raw actions up to
    /// 100.
    pub const HSR: Self = Self {
        max_base_speed: 1.0,
        base_jump_m: 0.05,
        joint_jump: 0.05,
        joint_margin: 0.03,
        blind_fraction: 0.95,
        near_m: 0.2,
        max_raw_action: 100.0,
    };
}

impl ControlConfig {
    /// 30 Hz, proprioception ≤ 2 periods old, depth ≤ 150 ms old (1.5 depth periods), HSR limits.
    pub const fn hsr(beta_range: (f32, f32), beta_default: f32) -> Self {
        Self {
            period: PERIOD_30HZ,
            max_proprio_age: PERIOD_30HZ.saturating_mul(2),
            max_depth_age: Duration::from_millis(150),
            beta_range,
            beta_default,
            beta_rule: BetaRule::HSR,
            limits: crate::action::HSR,
            plausibility: Plausibility::HSR,
        }
    }
}

/// One tick's sensor input.
#[derive(Clone, Copy, Debug)]
pub struct SensorFrame<'a> {
    /// When the proprioception was measured.
    pub proprio_stamp: Instant,
    /// The measured robot state.
    pub robot: RobotState,
    /// The task input.
    pub task: TaskInput,
    /// When the depth frame was captured.
    pub depth_stamp: Instant,
    /// The latest depth frame, row-major 87×58 z-depth in metres.
    pub depth: &'a [f32],
    /// True on the first tick of an episode.
    pub episode_start: bool,
}

/// Why a tick produced the safe command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SafeReason {
    /// Proprioception too old or stamped in the future.
    StaleProprio,
    /// A proprioceptive or task value was NaN or infinite.
    NonFiniteProprio,
    /// Depth too old or stamped in the future.
    StaleDepth,
    /// The depth buffer does not have 87×58 pixels.
    BadDepthShape,
    /// The task input does not match the policy's task.
    WrongTask,
    /// The policy returned an error (a shape inconsistency; not expected after loading).
    PolicyFault,
    /// The tick's time is earlier than the previous tick's.
    ClockBackwards,
    /// The base moved farther between two odometry samples than it can.
    OdometryJump,
    /// A joint moved faster than it can, or reads outside its limits.
    JointImplausible,
    /// Too many pixels without a usable return.
    DepthBlind,
    /// The same image for longer than the depth age limit, whatever its stamps.
    DepthFrozen,
    /// The policy's raw action was non-finite or implausibly large.
    ActionFault,
}

/// What produced a command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// The policy.
    Policy,
    /// The safe command, and why.
    Safe(SafeReason),
}

/// The command of one tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// Bounded setpoint for base, arm and gripper.
    pub setpoint: Setpoint,
    /// The raw policy action (zero on safe ticks), `[..actions]` used.
    pub raw_action: [f32; PICK_ACTIONS],
    /// Policy or safe.
    pub mode: Mode,
    /// The β the policy saw.
    pub beta: f32,
    /// Whether the requested β was clamped or replaced (NaN).
    pub beta_adjusted: bool,
}

/// Counters since construction.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Ticks run.
    pub ticks: u64,
    /// Ticks that gave the safe command.
    pub safe_ticks: u64,
    /// Deadlines missed (ticks that should have happened but did not).
    pub overruns: u64,
    /// Ticks with stale or future proprioception.
    pub stale_proprio: u64,
    /// Ticks with non-finite proprioceptive or task input.
    pub nonfinite_proprio: u64,
    /// Ticks with stale or future depth.
    pub stale_depth: u64,
    /// Depth pixels sanitised (NaN, ±∞ or out of range).
    pub depth_pixels_sanitised: u64,
    /// Ticks whose β was clamped or replaced.
    pub beta_adjusted: u64,
    /// Ticks earlier than the tick before.
    pub clock_backwards: u64,
    /// Ticks with implausible odometry.
    pub odometry_jumps: u64,
    /// Ticks with implausible joint readings.
    pub joint_implausible: u64,
    /// Ticks with a blind camera.
    pub depth_blind: u64,
    /// Ticks with a frozen camera.
    pub depth_frozen: u64,
    /// Ticks whose raw action was non-finite or implausibly large.
    pub action_faults: u64,
    /// Episode resets.
    pub resets: u64,
}

/// The student control loop.
#[derive(Debug)]
pub struct ControlLoop<'w, 'm> {
    policy: Policy<'w, 'm>,
    config: ControlConfig,
    post: Postprocessor,
    obs: &'m mut [f32],
    prev_raw: [f32; PICK_ACTIONS],
    beta: f32,
    /// Observes the ticks' start times: the overrun rule ([`crate::time`]).
    schedule: Schedule,
    last_tick: Option<Instant>,
    /// The last joint positions that passed the proprioception rules (where a safe stop holds
    /// the arm).
    last_joints: Option<[f32; obs::ARM_JOINTS]>,
    /// The last proprioceptive sample that passed the plausibility rules.
    last_sample: Option<Sample>,
    /// The hash of the last depth image checked and the capture stamp it was first seen with.
    last_image: Option<(u64, Instant)>,
    stats: Stats,
}

/// What the plausibility rules compare a proprioceptive sample with.
#[derive(Clone, Copy, Debug)]
struct Sample {
    stamp: Instant,
    position: [f32; 3],
    joints: [f32; obs::ARM_JOINTS],
}

fn fresh(now: Instant, stamp: Instant, max_age: Duration) -> bool {
    now.checked_since(stamp).is_some_and(|age| age <= max_age)
}

/// What one pass over a depth image finds: pixels without a usable return and the image's
/// FNV-1a hash over its bits.
fn survey(depth: &[f32], near_m: f32) -> (usize, u64) {
    let mut unusable = 0usize;
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    for &d in depth {
        // False for NaN and ±∞ too.
        let usable = d > near_m && d < f32::INFINITY;
        unusable += usize::from(!usable);
        hash = (hash ^ u64::from(d.to_bits())).wrapping_mul(0x0000_0100_0000_01b3);
    }
    (unusable, hash)
}

/// Seconds from `prev` to `next` (0 for samples out of order).
fn seconds_between(prev: &Sample, next: &Sample) -> f32 {
    next.stamp.saturating_since(prev.stamp).as_secs_f32()
}

/// Whether the base can have moved from `prev` to `next` (module docs, step 4).
fn plausible_base(prev: &Sample, next: &Sample, p: &Plausibility) -> bool {
    let d2: f32 = prev.position.iter().zip(&next.position).map(|(a, b)| (b - a) * (b - a)).sum();
    let reach = p.max_base_speed * seconds_between(prev, next) + p.base_jump_m;
    // Inputs are finite here (checked before), so `d2` is too.
    d2 <= reach * reach
}

/// Whether every joint can have moved from `prev` to `next` (module docs, step 4).
fn plausible_joints(prev: &Sample, next: &Sample, p: &Plausibility, l: &ActionLimits) -> bool {
    let dt = seconds_between(prev, next);
    prev.joints
        .iter()
        .zip(&next.joints)
        .zip(&l.joint_velocity)
        .all(|((a, b), v)| (b - a).abs() <= 1.5 * v * dt + p.joint_jump)
}

fn within_limits(q: &[f32; obs::ARM_JOINTS], p: &Plausibility, l: &ActionLimits) -> bool {
    q.iter()
        .zip(l.joint_lower.iter().zip(&l.joint_upper))
        .all(|(q, (lo, hi))| *q >= lo - p.joint_margin && *q <= hi + p.joint_margin)
}

impl<'w, 'm> ControlLoop<'w, 'm> {
    /// A loop around `policy` (a student), with `obs` as its observation buffer.
    ///
    /// # Errors
    /// [`PolicyError::BufferTooSmall`] if `obs` is shorter than the policy's observation.
    pub fn new(
        policy: Policy<'w, 'm>,
        config: ControlConfig,
        obs: &'m mut [f32],
    ) -> Result<Self, PolicyError> {
        let need = policy.spec().obs_len();
        let have = obs.len();
        let obs = obs.get_mut(..need).ok_or(PolicyError::BufferTooSmall {
            which: "obs",
            needed: need,
            have,
        })?;
        let (lo, hi) = config.beta_range;
        let beta = config.beta_default.max(lo).min(hi);
        Ok(Self {
            policy,
            config,
            post: Postprocessor::new(config.limits),
            obs,
            prev_raw: [0.0; PICK_ACTIONS],
            beta,
            schedule: Schedule::new(config.period),
            last_tick: None,
            last_joints: None,
            last_sample: None,
            last_image: None,
            stats: Stats::default(),
        })
    }

    /// Counters.
    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    /// The configuration.
    pub fn config(&self) -> &ControlConfig {
        &self.config
    }

    /// The policy (e.g. to inspect its recurrent state).
    pub fn policy(&self) -> &Policy<'w, 'm> {
        &self.policy
    }

    /// The observation of the last tick that stepped the policy (calibration and replay record
    /// it).
    pub fn observation(&self) -> &[f32] {
        self.obs
    }

    fn resolve_beta(&mut self, beta: f32, dt: f32, episode_start: bool) -> bool {
        let (lo, hi) = self.config.beta_range;
        if beta.is_nan() {
            return true;
        }
        let want = beta.max(lo).min(hi);
        let b = match self.config.beta_rule {
            _ if episode_start => want,
            BetaRule::Free => want,
            BetaRule::RateLimited(rate) => {
                let step = rate * dt;
                want.max(self.beta - step).min(self.beta + step)
            }
            BetaRule::EpisodeStart => self.beta,
        };
        self.beta = b;
        b.to_bits() != beta.to_bits()
    }

    fn safe(&mut self, reason: SafeReason, beta_adjusted: bool) -> Command {
        self.stats.safe_ticks += 1;
        // Hold the arm where it was last measured; without any finite measurement yet, at the
        // last commanded targets (or, before any command, at the post-processor's default).
        let setpoint = self.post.safe(self.last_joints.as_ref());
        self.prev_raw = [0.0; PICK_ACTIONS];
        Command {
            setpoint,
            raw_action: [0.0; PICK_ACTIONS],
            mode: Mode::Safe(reason),
            beta: self.beta,
            beta_adjusted,
        }
    }

    /// One control tick at time `now` (see the module docs for the rules).
    pub fn tick(&mut self, now: Instant, frame: &SensorFrame<'_>, beta: f32) -> Command {
        self.stats.ticks += 1;
        if self.last_tick.is_some_and(|t| now < t) {
            self.stats.clock_backwards += 1;
            self.schedule.restart();
            self.last_tick = Some(now);
            return self.safe(SafeReason::ClockBackwards, false);
        }
        self.stats.overruns += self.schedule.observe(now);
        // The loop's first tick starts its β as an episode start does.
        let first = self.last_tick.is_none();
        let dt = self.last_tick.map_or(self.config.period, |t| now.saturating_since(t));
        self.last_tick = Some(now);
        let dt = dt.max(Duration::from_micros(1)).as_secs_f32();

        if frame.episode_start {
            self.policy.reset();
            self.post.reset();
            self.prev_raw = [0.0; PICK_ACTIONS];
            self.stats.resets += 1;
        }
        let beta_adjusted = self.resolve_beta(beta, dt, frame.episode_start || first);
        if beta_adjusted {
            self.stats.beta_adjusted += 1;
        }

        let spec = self.policy.spec();
        if frame.task.task() != spec.task {
            return self.safe(SafeReason::WrongTask, beta_adjusted);
        }
        if !fresh(now, frame.proprio_stamp, self.config.max_proprio_age) {
            self.stats.stale_proprio += 1;
            return self.safe(SafeReason::StaleProprio, beta_adjusted);
        }
        if !frame.robot.is_finite() || !frame.task.is_finite() {
            self.stats.nonfinite_proprio += 1;
            return self.safe(SafeReason::NonFiniteProprio, beta_adjusted);
        }
        let (p, limits) = (self.config.plausibility, self.config.limits);
        let pose = &frame.robot.base_pose;
        let sample = Sample {
            stamp: frame.proprio_stamp,
            position: [pose[0], pose[1], pose[2]],
            joints: frame.robot.joint_pos,
        };
        if !within_limits(&sample.joints, &p, &limits) {
            self.stats.joint_implausible += 1;
            return self.safe(SafeReason::JointImplausible, beta_adjusted);
        }
        if let Some(prev) = self.last_sample
            && sample.stamp != prev.stamp
        {
            // The new sample becomes the reference either way: a jump to a new consistent state
            // (odometry re-initialised) stops one tick; a one-sample glitch stops two (the
            // jump away and the jump back).
            self.last_sample = Some(sample);
            if !plausible_base(&prev, &sample, &p) {
                self.stats.odometry_jumps += 1;
                return self.safe(SafeReason::OdometryJump, beta_adjusted);
            }
            if !plausible_joints(&prev, &sample, &p, &limits) {
                self.stats.joint_implausible += 1;
                return self.safe(SafeReason::JointImplausible, beta_adjusted);
            }
        } else if self.last_sample.is_none() {
            self.last_sample = Some(sample);
        }
        // Only a fresh, finite, plausible reading becomes where a safe stop holds the arm.
        self.last_joints = Some(frame.robot.joint_pos);
        if !fresh(now, frame.depth_stamp, self.config.max_depth_age) {
            self.stats.stale_depth += 1;
            return self.safe(SafeReason::StaleDepth, beta_adjusted);
        }
        if frame.depth.len() != DEPTH_LEN {
            return self.safe(SafeReason::BadDepthShape, beta_adjusted);
        }
        let (unusable, hash) = survey(frame.depth, p.near_m);
        if unusable as f32 >= p.blind_fraction * DEPTH_LEN as f32 {
            self.stats.depth_blind += 1;
            return self.safe(SafeReason::DepthBlind, beta_adjusted);
        }
        let since = match self.last_image {
            Some((h, since)) if h == hash => since,
            _ => frame.depth_stamp,
        };
        self.last_image = Some((hash, since));
        if !fresh(now, since, self.config.max_depth_age) {
            self.stats.depth_frozen += 1;
            return self.safe(SafeReason::DepthFrozen, beta_adjusted);
        }

        let (proprio, image) = match self.obs.split_at_mut_checked(spec.proprio) {
            Some(parts) => parts,
            None => return self.safe(SafeReason::PolicyFault, beta_adjusted),
        };
        let mut sanitised = 0u64;
        for (dst, &d) in image.iter_mut().zip(frame.depth) {
            let ok = (DEPTH_MIN..=DEPTH_MAX).contains(&d); // false for NaN
            sanitised += u64::from(!ok);
            let d = if d.is_nan() { DEPTH_MAX } else { d };
            *dst = d.max(DEPTH_MIN).min(DEPTH_MAX);
        }
        self.stats.depth_pixels_sanitised += sanitised;
        let prev = self.prev_raw;
        if obs::write_student_proprio(&frame.robot, &prev, &frame.task, self.beta, proprio).is_err()
        {
            return self.safe(SafeReason::PolicyFault, beta_adjusted);
        }
        let mut raw = [0.0f32; PICK_ACTIONS];
        let Some(out) = raw.get_mut(..spec.actions) else {
            return self.safe(SafeReason::PolicyFault, beta_adjusted);
        };
        if self.policy.step(self.obs, out).is_err() {
            return self.safe(SafeReason::PolicyFault, beta_adjusted);
        }
        if !out.iter().all(|a| a.abs() <= p.max_raw_action) {
            self.stats.action_faults += 1;
            return self.safe(SafeReason::ActionFault, beta_adjusted);
        }
        let setpoint = self.post.apply(out, &frame.robot.joint_pos, dt);
        self.prev_raw = raw;
        Command { setpoint, raw_action: raw, mode: Mode::Policy, beta: self.beta, beta_adjusted }
    }
}

impl Command {
    /// Whether the base is commanded to stand still.
    pub fn base_stopped(&self) -> bool {
        self.setpoint.base_twist.iter().all(|&v| v == 0.0)
    }
    /// Whether the gripper is held.
    pub fn gripper_held(&self) -> bool {
        self.setpoint.gripper == Gripper::Hold
    }
}
