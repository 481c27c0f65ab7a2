//! `ramm deploy`: the navigation student on a real HSR-B over ROS 1.
//!
//! ```text
//! weights + manifest ─▶ Policy ─▶ ControlLoop (30 Hz, β live) ─▶ Cycle + Safety ─▶ RosHsr ─▶ /hsrb/…
//!        /ramm/beta, /ramm/goal, /ramm/episode_start ─┘                  /ramm/status ◀─┘
//! ```
//!
//! Start-up, each step refusing with a clear error: load the blob and its manifest (a
//! navigation student); connect to the master; command the head to the pose the student was
//! trained with (pan 0, tilt −30°) and wait for it; wait for joint states, odometry, a depth
//! frame and a released run-stop; check that the robot's camera covers enough of the trained
//! camera's view. Then the HAL's real-time runner ticks at 30 Hz until SIGINT/SIGTERM, the
//! tick limit, or the master's loss; every end sends a zero twist and holds the arm.
//!
//! Operator inputs (topics of this node, all optional but the goal):
//! - `/ramm/goal` (`geometry_msgs/PointStamped`): the end-effector target, in `odom` (kept
//!   fixed in the world and transformed into the current base frame every tick) or in
//!   `base_footprint`/`base_link` (taken into `odom` when it arrives). Another frame, or a
//!   non-finite point, is refused and counted. Without a goal the robot stands still.
//! - `/ramm/beta` (`std_msgs/Float64`): the risk parameter, within the manifest's range; a
//!   value outside it (or not finite) is refused and counted and the previous one kept. A new β
//!   mid-episode reaches the policy at most 1 per second (`BetaRule::HSR`).
//! - `/ramm/episode_start` (`std_msgs/Empty`): the next tick starts an episode (the odometry
//!   origin and the policy's memory reset).
//!
//! Telemetry: `/ramm/status` (`std_msgs/String`, latched, 5 Hz): mode, safe-stop reason, β, goal
//! in the base frame and the counters, as `key=value` pairs; `/ramm/tick` (every tick): what the
//! tick used and sent, so that `ramm replay-bag` can replay a recorded session
//! ([`crate::session`]).

use anyhow::{Context, Result, bail};
use ramm_core::camera::{self, Camera, DepthImage};
use ramm_core::control::{BetaRule, ControlConfig, ControlLoop, Mode};
use ramm_core::obs::{DEPTH_LEN, TaskInput};
use ramm_hal::cycle::{Cycle, TickInput};
use ramm_hal::device::{DepthCamera, EStop, JointSensor, OdometrySensor, Poll};
use ramm_hal::ros::hsr::{HsrRosConfig, RosHsr, Topics};
use ramm_hal::ros::msg::{Empty, Float64, PointStamped, Text};
use ramm_hal::ros::node::{NodeConfig, Publisher};
use ramm_hal::runner::{Periodic, Runner, RunnerConfig, StdTime, TickInfo};
use ramm_hal::safety::SafetyConfig;
use ramm_hal::types::Odometry;
use ramm_hal::units::Instant;
use ramm_host::policy_file::{LoopBuffers, PolicyFile};
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

/// Arguments of `ramm deploy`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The navigation student's blob (its manifest `.json` beside it).
    #[arg(long, default_value = "weights/blobs/nav-student-cpu.rmw")]
    weights: PathBuf,
    /// The ROS master (default: `ROS_MASTER_URI`, else http://localhost:11311).
    #[arg(long)]
    master: Option<String>,
    /// This node's name.
    #[arg(long, default_value = "ramm_deploy")]
    name: String,
    /// β at the start (default: the manifest's risk-neutral end: Wang 0, CVaR 1).
    #[arg(long, allow_hyphen_values = true)]
    beta: Option<f32>,
    /// Run a student whose training camera differs from the robot's (beyond 5 % in focal
    /// length or 1 px in principal point at 87×58), the robot's image reprojected into it.
    #[arg(long)]
    allow_other_camera: bool,
    /// With --allow-other-camera: refuse when the robot's camera covers less than this
    /// fraction of the trained camera's view.
    #[arg(long, default_value_t = 0.9)]
    min_coverage: f32,
    /// The robot camera's range of valid readings in metres, `lo,hi` (default: the HSR-B's
    /// Xtion, 0.5,9.2); readings outside it are no return.
    #[arg(long, value_parser = parse_range)]
    depth_range: Option<(f32, f32)>,
    /// Stop after this many ticks (default: until SIGINT/SIGTERM).
    #[arg(long)]
    ticks: Option<u64>,
    /// Do not ask for SCHED_FIFO and locked memory.
    #[arg(long)]
    no_realtime: bool,
    /// Remap a robot topic, ROS style: `--remap /hsrb/odom:=/odom` (any name of the topic
    /// table, `ramm_hal::ros::hsr::Topics`; repeatable).
    #[arg(long, value_name = "FROM:=TO")]
    remap: Vec<String>,
}

/// `topics` with the `from:=to` remappings applied; a `from` that names no topic of the table
/// is an error.
pub fn remap(mut topics: Topics, remaps: &[String]) -> Result<Topics> {
    for r in remaps {
        let (from, to) =
            r.split_once(":=").with_context(|| format!("--remap {r:?}: want FROM:=TO"))?;
        if to.is_empty() {
            bail!("--remap {r:?}: an empty topic name");
        }
        let t = &mut topics;
        let slots = [
            &mut t.command_velocity,
            &mut t.arm_command,
            &mut t.head_command,
            &mut t.gripper_command,
            &mut t.joint_states,
            &mut t.odom,
            &mut t.depth_image,
            &mut t.camera_info,
            &mut t.runstop,
        ];
        let mut hit = false;
        for slot in slots.into_iter().chain(t.bumpers.iter_mut()) {
            if slot == from {
                *slot = to.to_string();
                hit = true;
            }
        }
        if !hit {
            bail!("--remap {r:?}: {from} is not one of the robot's topics");
        }
    }
    Ok(topics)
}

pub fn parse_range(s: &str) -> Result<(f32, f32), String> {
    let (a, b) = s.split_once(',').ok_or_else(|| format!("{s:?}: want lo,hi"))?;
    let p = |x: &str| x.trim().parse::<f32>().map_err(|e| format!("{x:?}: {e}"));
    let (lo, hi) = (p(a)?, p(b)?);
    if lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo < hi {
        Ok((lo, hi))
    } else {
        Err(format!("{s:?}: want finite 0 <= lo < hi"))
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// What the operator topics delivered.
#[derive(Debug, Default)]
struct Operator {
    beta: Option<f32>,
    /// The goal in the odometry frame; a base-frame goal waits for an odometry sample.
    goal_odom: Option<[f32; 3]>,
    goal_base_pending: Option<[f32; 3]>,
    episode_start: bool,
    beta_refused: u64,
    goal_refused: u64,
}

/// The control loop `ramm deploy` runs `policy` in (its parsed `blob`): the HSR's 30 Hz
/// configuration, β within the manifest's range starting at `beta`, rate-limited (`BetaRule::HSR`).
/// `ramm replay-bag` builds the same one.
pub fn deployed_loop<'a>(
    policy: &PolicyFile,
    blob: &'a ramm_core::weights::Blob<'a>,
    beta: f32,
    b: &'a mut LoopBuffers,
) -> Result<ControlLoop<'a, 'a>> {
    let range = policy.risk.beta_range();
    let config = ControlConfig { beta_rule: BetaRule::HSR, ..ControlConfig::hsr(range, beta) };
    b.control_loop(blob, config).context("policy")
}

/// A point of the base frame in the odometry frame of `odom`.
pub fn base_to_odom(p: [f32; 3], odom: &Odometry) -> [f32; 3] {
    let (s, c) = odom.yaw.get().sin_cos();
    [odom.x.get() + c * p[0] - s * p[1], odom.y.get() + s * p[0] + c * p[1], p[2]]
}

/// A point of the odometry frame in the base frame of `odom`.
fn odom_to_base(p: [f32; 3], odom: &Odometry) -> [f32; 3] {
    let (s, c) = odom.yaw.get().sin_cos();
    let (dx, dy) = (p[0] - odom.x.get(), p[1] - odom.y.get());
    [c * dx + s * dy, -s * dx + c * dy, p[2]]
}

/// Whether `robot` (any size) is `trained` (87×58) within 5 % in focal length and 1 px in
/// principal point, at the policy's size.
fn same_camera(robot: &Camera, trained: &Camera) -> bool {
    let r = robot.at_policy_size();
    let t = trained.at_policy_size();
    let focal = |a: f32, b: f32| (a / b - 1.0).abs() <= 0.05;
    focal(r.fx, t.fx)
        && focal(r.fy, t.fy)
        && (r.cx - t.cx).abs() <= 1.0
        && (r.cy - t.cy).abs() <= 1.0
}

/// The fraction of the policy camera's view that `robot` covers.
fn coverage(robot: &Camera, policy: &Camera) -> Result<f32> {
    let px = vec![2.0f32; robot.len()];
    let mut out = vec![0.0; DEPTH_LEN];
    let c = camera::reproject(
        DepthImage::Metres(&px),
        robot,
        usize::from(robot.width),
        (0.0, f32::INFINITY),
        &policy.at_policy_size(),
        &mut out,
    )
    .context("camera")?;
    Ok(c.covered_fraction())
}

struct Deploy<'w, 'm> {
    hsr: RosHsr,
    trace: Publisher<Text>,
    cycle: Cycle,
    ctl: ControlLoop<'w, 'm>,
    operator: Arc<Mutex<Operator>>,
    status: Publisher<Text>,
    depth: Vec<f32>,
    depth_stamp: Instant,
    beta: f32,
    first: bool,
    last_mode: String,
    policy_ticks: u64,
    safe_ticks: u64,
}

impl Deploy<'_, '_> {
    fn goal_in_base(&mut self) -> Option<[f32; 3]> {
        let odom = self.hsr.odometry().ok().flatten()?.value;
        let mut op = lock(&self.operator);
        if let Some(p) = op.goal_base_pending.take() {
            op.goal_odom = Some(base_to_odom(p, &odom));
        }
        op.goal_odom.map(|g| odom_to_base(g, &odom))
    }

    fn publish_status(&mut self, goal: Option<[f32; 3]>) {
        let op = lock(&self.operator);
        let s = self.cycle.safety().stats();
        let c = self.ctl.stats();
        let h = self.hsr.stats();
        let goal = goal.map_or("none".into(), |g| format!("{:.3},{:.3},{:.3}", g[0], g[1], g[2]));
        let text = format!(
            "mode={} beta={:.3} goal={goal} ticks={} policy_ticks={} safe_ticks={} \
             stale_depth={} stale_proprio={} estops={} faults={} beta_refused={} goal_refused={} \
             incomplete_joint_states={} bad_images={} master_lost={}",
            self.last_mode,
            self.beta,
            c.ticks,
            self.policy_ticks,
            self.safe_ticks,
            c.stale_depth,
            c.stale_proprio,
            s.estops,
            s.faults,
            op.beta_refused,
            op.goal_refused,
            h.incomplete_joint_states,
            h.bad_images,
            h.master_lost,
        );
        drop(op);
        self.status.publish(&Text(text));
    }
}

impl Periodic for Deploy<'_, '_> {
    fn tick(&mut self, info: &TickInfo) -> ControlFlow<()> {
        let now = info.now;
        let mut depth_used = None;
        if let Ok(Some(t)) = self.hsr.depth_frame(&mut self.depth) {
            self.depth_stamp = t;
        }
        if let Some(id) = self.hsr.taken()[2] {
            depth_used = Some((id, self.depth_stamp.as_micros()));
        }
        let poll_errors = self.cycle.stats().poll_errors;
        let goal = self.goal_in_base();
        let (start, beta) = {
            let mut op = lock(&self.operator);
            (std::mem::take(&mut op.episode_start), op.beta)
        };
        if let Some(b) = beta {
            self.beta = b;
        }
        let episode_start = self.first || start;
        let verdict = match goal {
            Some(ee_target) => {
                self.first = false;
                let input = TickInput {
                    task: TaskInput::Navigation { ee_target },
                    depth: &self.depth,
                    depth_stamp: self.depth_stamp,
                    episode_start,
                };
                let (ctl, beta) = (&mut self.ctl, self.beta);
                let r = self.cycle.tick(now, &mut self.hsr, &input, |f| ctl.tick(now, f, beta));
                if let Some(Mode::Safe(reason)) = r.command.map(|c| c.mode) {
                    self.last_mode = format!("safe:{reason:?}");
                } else if r.verdict.stop.is_none() {
                    self.last_mode = "policy".into();
                }
                r.verdict
            }
            None => {
                // No goal: nothing to drive to; the command timeout holds the robot.
                let s = self.cycle.sense(now, &mut self.hsr);
                self.last_mode = "no-goal".into();
                self.cycle.actuate(now, &mut self.hsr, None, s.joints.as_ref())
            }
        };
        let [j, o, _] = self.hsr.taken();
        let js = self.hsr.joint_state().ok().flatten().map(|s| s.stamp.as_micros());
        let os = self.hsr.odometry().ok().flatten().map(|s| s.stamp.as_micros());
        let trace = crate::session::TickTrace {
            k: info.index,
            now_us: now.as_micros(),
            used: [j.zip(js), o.zip(os), depth_used],
            goal,
            beta: self.beta,
            start: episode_start && goal.is_some(),
            estop: self.hsr.engaged().unwrap_or(true),
            poll_error: (self.cycle.stats().poll_errors > poll_errors)
                .then(|| self.cycle.stats().last_error)
                .flatten(),
            twist: verdict.twist.to_array(),
        };
        self.trace.publish(&Text(trace.encode()));
        if let Some(stop) = verdict.stop {
            self.safe_ticks += 1;
            if goal.is_some() && !self.last_mode.starts_with("safe:") {
                self.last_mode = format!("stop:{stop:?}");
            }
        } else {
            self.policy_ticks += 1;
        }
        if info.index.is_multiple_of(6) {
            self.publish_status(goal);
        }
        ControlFlow::Continue(())
    }

    fn shutdown(&mut self, now: Instant) {
        self.cycle.safety_mut().shut_down();
        let s = self.cycle.sense(now, &mut self.hsr);
        let v = self.cycle.actuate(now, &mut self.hsr, None, s.joints.as_ref());
        debug_assert!(v.base_stopped());
        self.last_mode = "shutdown".into();
        self.publish_status(None);
    }
}

/// Polls until joint states, odometry and a depth frame are fresh and the run-stop released.
fn wait_ready(hsr: &mut RosHsr, clock: &mut StdTime, within: Duration) -> Result<()> {
    use ramm_hal::device::Clock;
    let t0 = std::time::Instant::now();
    let mut depth = vec![0.0; DEPTH_LEN];
    loop {
        let now = clock.now();
        hsr.poll(now)?;
        let fresh =
            |s: Option<Instant>| s.is_some_and(|s| now.saturating_since(s).as_micros() < 200_000);
        let j = fresh(hsr.joint_state().ok().flatten().map(|s| s.stamp));
        let o = fresh(hsr.odometry().ok().flatten().map(|s| s.stamp));
        let d = fresh(hsr.depth_frame(&mut depth).ok().flatten());
        let released = !hsr.engaged().unwrap_or(true);
        if j && o && d && released {
            return Ok(());
        }
        if t0.elapsed() > within {
            let t = &hsr.config().topics;
            let mut missing = Vec::new();
            for (ok, what) in
                [(j, &t.joint_states), (o, &t.odom), (d, &t.depth_image), (released, &t.runstop)]
            {
                if !ok {
                    missing.push(what.as_str());
                }
            }
            bail!(
                "after {} s the robot still lacks: {} (fresh joint states, odometry and depth, \
                 and a released run-stop are needed)",
                within.as_secs(),
                missing.join(", ")
            );
        }
        std::thread::sleep(Duration::from_millis(33));
    }
}

pub fn main(a: &Args) -> Result<()> {
    let policy = PolicyFile::load("deploy", &a.weights)?;
    if !policy.spec.name().starts_with("nav-student") {
        bail!(
            "{} is a {} policy: ramm deploy drives the navigation student (a pick student needs \
             the object's pose, which the HSR publishes nowhere)",
            a.weights.display(),
            policy.spec.name()
        );
    }
    let risk = policy.risk;
    let beta = a.beta.unwrap_or(match risk.distortion {
        ramm_core::risk::Distortion::Cvar => risk.beta_max,
        _ => 0.0f32.max(risk.beta_min).min(risk.beta_max),
    });
    if !(beta.is_finite() && (risk.beta_min..=risk.beta_max).contains(&beta)) {
        bail!(
            "β {beta} is outside the range the policy was trained on [{}, {}]",
            risk.beta_min,
            risk.beta_max
        );
    }
    let mut node = NodeConfig::from_env(&a.name);
    if let Some(m) = &a.master {
        node.master_uri = m.clone();
    }
    let master = node.master_uri.clone();
    let trained = policy.camera;
    let defaults = HsrRosConfig::default();
    let cfg = HsrRosConfig {
        topics: remap(defaults.topics.clone(), &a.remap)?,
        policy_camera: trained.camera(),
        depth_range: a.depth_range.unwrap_or(defaults.depth_range),
        ..defaults
    };
    let mut hsr = RosHsr::connect(node, cfg.clone())
        .with_context(|| format!("connecting to the ROS master at {master}"))?;
    eprintln!("deploy: connected to {master} as {}", hsr.node().uri());

    let operator = Arc::new(Mutex::new(Operator::default()));
    let op = Arc::clone(&operator);
    let (lo, hi) = risk.beta_range();
    let subs = hsr.node();
    let _beta = subs.subscribe("/ramm/beta", move |m: Float64| {
        let b = m.0 as f32;
        let mut o = lock(&op);
        if b.is_finite() && (lo..=hi).contains(&b) {
            o.beta = Some(b);
        } else {
            o.beta_refused += 1;
        }
    })?;
    let op = Arc::clone(&operator);
    let _goal = subs.subscribe("/ramm/goal", move |m: PointStamped| {
        let p = m.point.map(|v| v as f32);
        let mut o = lock(&op);
        if !p.iter().all(|v| v.is_finite()) {
            o.goal_refused += 1;
            return;
        }
        match m.header.frame_id.trim_start_matches('/') {
            "odom" => o.goal_odom = Some(p),
            "base_footprint" | "base_link" => o.goal_base_pending = Some(p),
            _ => o.goal_refused += 1,
        }
    })?;
    let op = Arc::clone(&operator);
    let _start =
        subs.subscribe("/ramm/episode_start", move |_: Empty| lock(&op).episode_start = true)?;
    let status = subs.advertise::<Text>("/ramm/status", true)?;
    let trace = subs.advertise::<Text>(crate::session::TICK_TOPIC, false)?;

    // The head pose of training: pan 0, tilt −30°.
    let head = [0.0, -std::f64::consts::FRAC_PI_6];
    let mut clock = StdTime::new();
    hsr.command_head(head, Duration::from_secs(1));
    let t0 = std::time::Instant::now();
    loop {
        use ramm_hal::device::Clock;
        hsr.poll(clock.now())?;
        let [pan, tilt] = hsr.head_pose();
        if (f64::from(pan) - head[0]).abs() < 0.02 && (f64::from(tilt) - head[1]).abs() < 0.02 {
            break;
        }
        if t0.elapsed() > Duration::from_secs(5) {
            bail!("the head did not reach pan 0, tilt -0.524 within 5 s (at {pan}, {tilt})");
        }
        hsr.command_head(head, Duration::from_secs(1));
        std::thread::sleep(Duration::from_millis(50));
    }
    wait_ready(&mut hsr, &mut clock, Duration::from_secs(10))?;
    let cam = hsr.camera().context("no camera_info")?;
    let covered = coverage(&cam, &cfg.policy_camera)?;
    let (fh, fv) = cam.fov_deg();
    let (ph, pv) = cfg.policy_camera.fov_deg();
    eprintln!(
        "deploy: the robot's camera ({}x{}, {fh:.1}° x {fv:.1}°) covers {:.0} % of the view of \
         the camera the student was trained with ({}, {ph:.1}° x {pv:.1}°)",
        cam.width,
        cam.height,
        covered * 100.0,
        trained.name(),
    );
    if !same_camera(&cam, &cfg.policy_camera) {
        if !a.allow_other_camera {
            bail!(
                "the robot's camera is not the one the student was trained with ({}): its \
                 intrinsics at 87x58 are {:?}, the trained camera's {:?}; a student trained for \
                 this camera is needed (or --allow-other-camera to run reprojected)",
                trained.name(),
                cam.at_policy_size(),
                cfg.policy_camera
            );
        }
        if covered < a.min_coverage {
            bail!(
                "the robot's camera covers {:.0} % of the view the policy was trained with, less \
                 than --min-coverage {:.0} %",
                covered * 100.0,
                a.min_coverage * 100.0
            );
        }
    }

    let blob = policy.blob();
    let mut buffers = LoopBuffers::new(policy.spec);
    let ctl = deployed_loop(&policy, &blob, beta, &mut buffers)?;
    let mut cycle = Cycle::new(SafetyConfig::HSR);
    let engaged = hsr.engaged().unwrap_or(true);
    cycle.safety_mut().reset(engaged);
    let mut task = Deploy {
        hsr,
        trace,
        cycle,
        ctl,
        operator,
        status,
        depth: vec![0.0; DEPTH_LEN],
        depth_stamp: Instant::ZERO,
        beta,
        first: true,
        last_mode: "start".into(),
        policy_ticks: 0,
        safe_ticks: 0,
    };
    // A recorder started before this node gets every tick from the first.
    if !task.trace.wait_for_registered(Duration::from_secs(2)) {
        eprintln!(
            "deploy: a subscriber of {} did not connect within 2 s",
            crate::session::TICK_TOPIC
        );
    }
    ramm_hal::rt::stop_on_signals();
    let mut rc = RunnerConfig { max_ticks: a.ticks, ..RunnerConfig::default() };
    if a.no_realtime {
        rc.realtime = ramm_hal::rt::RtRequest { fifo_priority: None, lock_memory: false };
    }
    eprintln!("deploy: running at 30 Hz, β {beta} (range [{lo}, {hi}]); waiting for /ramm/goal");
    let report = Runner::new(clock, rc).run(&mut task);
    eprintln!(
        "deploy: stopped ({:?}) after {} ticks ({} driving, {} stopped, {} deadlines skipped); \
         wake-up lateness p99 {} us, max {} us; real-time: {:?}",
        report.stopped_by,
        report.ticks,
        task.policy_ticks,
        task.safe_ticks,
        report.skipped,
        report.lateness.quantile(0.99),
        report.lateness.max(),
        report.rt,
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use ramm_hal::units::{Metres, Radians};

    #[test]
    fn remappings_rename_the_robot_topics_and_unknown_ones_are_refused() {
        let t = remap(
            Topics::default(),
            &["/hsrb/odom:=/odom".into(), "/hsrb/base_b_bumper_sensor:=/b".into()],
        )
        .unwrap();
        assert_eq!(t.odom, "/odom");
        assert_eq!(t.bumpers[1], "/b");
        assert_eq!(t.joint_states, Topics::default().joint_states);
        assert!(remap(Topics::default(), &["/nothing:=/x".into()]).is_err());
        assert!(remap(Topics::default(), &["/hsrb/odom=/x".into()]).is_err());
        assert!(remap(Topics::default(), &["/hsrb/odom:=".into()]).is_err());
    }

    #[test]
    fn a_goal_survives_the_round_trip_through_the_odometry_frame() {
        let odom =
            Odometry { x: Metres(1.0), y: Metres(-2.0), yaw: Radians(0.8), ..Default::default() };
        let p = [1.5, 0.5, 0.7];
        let q = odom_to_base(base_to_odom(p, &odom), &odom);
        for (a, b) in p.iter().zip(q) {
            assert!((a - b).abs() < 1e-5, "{p:?} {q:?}");
        }
        // A goal straight ahead of a robot facing +y lies at +y in the odometry frame.
        let facing_y = Odometry { yaw: Radians(std::f32::consts::FRAC_PI_2), ..Default::default() };
        let g = base_to_odom([2.0, 0.0, 0.5], &facing_y);
        assert!(g[0].abs() < 1e-6 && (g[1] - 2.0).abs() < 1e-6 && g[2] == 0.5, "{g:?}");
    }

    #[test]
    fn a_camera_is_the_trained_one_within_the_tolerance_at_the_policy_size() {
        let x = Camera::XTION;
        assert!(same_camera(&x, &x.at_policy_size()));
        assert!(!same_camera(&x, &Camera::HSR_HEAD));
        assert!(same_camera(&Camera { fx: x.fx * 1.04, ..x }, &x.at_policy_size()));
        assert!(!same_camera(&Camera { fx: x.fx * 1.06, ..x }, &x.at_policy_size()));
        // 1 px at 87 columns is 7.4 px at 640.
        assert!(same_camera(&Camera { cx: x.cx + 7.0, ..x }, &x.at_policy_size()));
        assert!(!same_camera(&Camera { cx: x.cx + 8.0, ..x }, &x.at_policy_size()));
    }

    #[test]
    fn the_xtion_covers_a_quarter_of_the_trained_camera_and_the_trained_camera_all_of_it() {
        let x = coverage(&Camera::XTION, &Camera::HSR_HEAD).unwrap();
        assert!((0.2..0.35).contains(&x), "{x}");
        assert_eq!(coverage(&Camera::HSR_HEAD, &Camera::HSR_HEAD).unwrap(), 1.0);
    }
}
