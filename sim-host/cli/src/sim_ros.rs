//! `ramm sim-ros`: the simulated HSR-B behind a ROS 1 façade, in real time — the robot side of
//! `ramm deploy` without a robot.
//!
//! It publishes what an HSR-B publishes (joint states and odometry every 30 Hz step, the head
//! camera's 87×58 depth image and its `camera_info` at 10 Hz, the run-stop and bumpers), follows
//! `/hsrb/command_velocity`, the arm and head trajectories, and plays navigation episodes of one
//! seed one after the other: at each episode's start it publishes `/ramm/episode_start` and the
//! goal on `/ramm/goal` (in `odom`), then steps the simulator at 30 Hz on the latest commands
//! (a twist older than 100 ms counts as zero) until the episode ends.
//!
//! With `--policy` it first plays the same episodes in-process on the deployment path
//! (`ControlLoop → Cycle → SimBackend`, simulated time) and, at the end, compares the successes
//! over ROS with them: the exit status is non-zero when they differ by more than `--margin`.

use anyhow::{Context, Result, bail};
use ramm_core::action::{Gripper, Setpoint};
use ramm_core::obs::{DEPTH_H, DEPTH_W};
use ramm_hal::ros::hsr::{ARM_JOINT_NAMES, HAND_JOINT, HEAD_JOINTS};
use ramm_hal::ros::msg::{self, Bool, Empty, PointStamped};
use ramm_hal::ros::node::{Node, NodeConfig, Publisher};
use ramm_hal::ros::wire::Time;
use ramm_hal::sim::SimWorld;
use ramm_host::hal_sim::{EpisodeId, NavWorld, StudentBuffers, student_episode};
use ramm_sim::env::config::NavConfig;
use ramm_sim::env::nav::NavOutcome;
use ramm_sim::sensors::CameraModel;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant as StdInstant};

/// Arguments of `ramm sim-ros`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The ROS master (default: `ROS_MASTER_URI`, else http://localhost:11311).
    #[arg(long)]
    master: Option<String>,
    /// Episodes to play.
    #[arg(long, default_value_t = 10)]
    episodes: u64,
    /// Seed of the episodes (the rooms of `ramm run --seed`).
    #[arg(long, default_value_t = 1000)]
    seed: u64,
    /// Curriculum level (default: the top one).
    #[arg(long)]
    level: Option<u32>,
    /// The head camera: hsr-head (the authors') or xtion.
    #[arg(long, default_value = "hsr-head")]
    camera: String,
    /// The student `ramm deploy` runs: play the same episodes in-process first and compare.
    #[arg(long)]
    policy: Option<PathBuf>,
    /// β of the in-process episodes (the one `ramm deploy` is started with).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    beta: f32,
    /// Largest accepted difference in successes between ROS and in-process.
    #[arg(long, default_value_t = 2)]
    margin: u64,
    /// Give up when no command has arrived for this many seconds.
    #[arg(long, default_value_t = 30.0)]
    idle_timeout: f64,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The latest commands.
#[derive(Debug, Default)]
struct Commands {
    twist: Option<([f32; 3], StdInstant)>,
    arm: Option<[f32; 5]>,
    head: [f32; 2],
    gripper: Option<Gripper>,
    any: Option<StdInstant>,
}

struct Robot {
    joints: Publisher<msg::JointState>,
    odom: Publisher<msg::Odometry>,
    depth: Publisher<msg::Image>,
    info: Publisher<msg::CameraInfo>,
    runstop: Publisher<Bool>,
    bumpers: [Publisher<Bool>; 2],
    goal: Publisher<PointStamped>,
    start: Publisher<Empty>,
    camera: ramm_core::camera::Camera,
}

impl Robot {
    fn new(node: &Node, camera: CameraModel) -> Result<Self> {
        let t = ramm_hal::ros::hsr::Topics::default();
        Ok(Self {
            joints: node.advertise(&t.joint_states, false)?,
            odom: node.advertise(&t.odom, false)?,
            depth: node.advertise(&t.depth_image, false)?,
            info: node.advertise(&t.camera_info, false)?,
            runstop: node.advertise(&t.runstop, false)?,
            bumpers: [node.advertise(&t.bumpers[0], false)?, node.advertise(&t.bumpers[1], false)?],
            goal: node.advertise("/ramm/goal", true)?,
            start: node.advertise("/ramm/episode_start", false)?,
            camera: camera.camera(),
        })
    }

    /// Joint states and odometry now; with `depth`, the image, camera model, run-stop and
    /// bumpers too.
    fn publish(&self, world: &mut NavWorld, head: [f32; 2], depth: bool) {
        let stamp = Time::now();
        let j = world.joint_state();
        let mut name: Vec<String> = ARM_JOINT_NAMES.iter().map(|s| s.to_string()).collect();
        name.push(HAND_JOINT.into());
        name.extend(HEAD_JOINTS.iter().map(|s| s.to_string()));
        let mut position: Vec<f64> = j.position.to_array().iter().map(|&v| f64::from(v)).collect();
        position.push(f64::from(j.hand.0));
        position.extend(head.iter().map(|&v| f64::from(v)));
        let mut velocity: Vec<f64> = j.velocity.to_array().iter().map(|&v| f64::from(v)).collect();
        velocity.extend([f64::from(j.hand_velocity.0), 0.0, 0.0]);
        self.joints.publish(&msg::JointState {
            header: msg::Header::new(stamp, ""),
            name,
            position,
            velocity,
            effort: Vec::new(),
        });
        let o = world.odometry();
        let half = f64::from(o.yaw.0) / 2.0;
        self.odom.publish(&msg::Odometry {
            header: msg::Header::new(stamp, "odom"),
            child_frame_id: "base_footprint".into(),
            position: [f64::from(o.x.0), f64::from(o.y.0), 0.0],
            orientation: [0.0, 0.0, half.sin(), half.cos()],
            twist: msg::Twist {
                linear: [f64::from(o.twist.vx.0), f64::from(o.twist.vy.0), 0.0],
                angular: [0.0, 0.0, f64::from(o.twist.wz.0)],
            },
            ..Default::default()
        });
        if !depth {
            return;
        }
        let Some((px, _)) = world.depth() else { return };
        let c = &self.camera;
        let k = [
            f64::from(c.fx),
            0.0,
            f64::from(c.cx) - 0.5,
            0.0,
            f64::from(c.fy),
            f64::from(c.cy) - 0.5,
            0.0,
            0.0,
            1.0,
        ];
        let header = msg::Header::new(stamp, "head_rgbd_sensor_rgb_frame");
        self.info.publish(&msg::CameraInfo {
            header: header.clone(),
            height: DEPTH_H as u32,
            width: DEPTH_W as u32,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k,
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [k[0], 0.0, k[2], 0.0, 0.0, k[4], k[5], 0.0, 0.0, 0.0, 1.0, 0.0],
            ..Default::default()
        });
        self.depth.publish(&msg::Image {
            header,
            height: DEPTH_H as u32,
            width: DEPTH_W as u32,
            encoding: "32FC1".into(),
            is_bigendian: 0,
            step: (DEPTH_W * 4) as u32,
            data: px.iter().flat_map(|v| v.to_le_bytes()).collect(),
        });
        self.runstop.publish(&Bool(false));
        for b in &self.bumpers {
            b.publish(&Bool(false));
        }
    }
}

fn success_count(outcomes: &[NavOutcome]) -> u64 {
    outcomes.iter().filter(|&&o| o == NavOutcome::Success).count() as u64
}

pub fn main(a: &Args) -> Result<()> {
    let camera = CameraModel::from_name(&a.camera)
        .with_context(|| format!("camera {:?}: hsr-head or xtion", a.camera))?;
    let cfg = NavConfig { camera, ..NavConfig::default() };
    let level = a.level.unwrap_or(cfg.levels - 1);
    let reference = match &a.policy {
        None => None,
        Some(p) => {
            let policy = ramm_host::policy_file::PolicyFile::load("policy", p)?;
            if policy.camera != camera {
                bail!(
                    "{} was trained with the {} camera, not {}",
                    p.display(),
                    policy.camera.name(),
                    camera.name()
                );
            }
            let blob = policy.blob();
            let mut b = StudentBuffers::new(policy.spec);
            let shared = Arc::new(cfg.clone());
            let range = policy.risk.beta_range();
            let mut out = Vec::new();
            for ep in 0..a.episodes {
                let id = EpisodeId::new(level, a.seed, ep, a.beta);
                out.push(
                    student_episode::<ramm_sim::env::nav::NavTask>(
                        &shared, id, &blob, range, &mut b, None, None,
                    )?
                    .outcome,
                );
            }
            eprintln!("sim-ros: in-process, the same episodes: {out:?}");
            Some(out)
        }
    };

    let mut nc = NodeConfig::from_env("ramm_sim_hsr");
    if let Some(m) = &a.master {
        nc.master_uri = m.clone();
    }
    let node = Node::start(nc)?;
    let robot = Robot::new(&node, camera)?;
    let cmds = Arc::new(Mutex::new(Commands { head: [0.0, 0.0], ..Default::default() }));
    let t = ramm_hal::ros::hsr::Topics::default();
    let c = Arc::clone(&cmds);
    let _twist = node.subscribe(&t.command_velocity, move |m: msg::Twist| {
        let mut c = lock(&c);
        let now = StdInstant::now();
        c.twist = Some(([m.linear[0] as f32, m.linear[1] as f32, m.angular[2] as f32], now));
        c.any = Some(now);
    })?;
    let by_name = |m: &msg::JointTrajectory, names: &[&str]| -> Option<Vec<f32>> {
        let p = m.points.first()?;
        names
            .iter()
            .map(|n| {
                let i = m.joint_names.iter().position(|x| x == n)?;
                p.positions.get(i).map(|&v| v as f32)
            })
            .collect()
    };
    let c = Arc::clone(&cmds);
    let _arm = node.subscribe(&t.arm_command, move |m: msg::JointTrajectory| {
        if let Some(q) = by_name(&m, &ARM_JOINT_NAMES) {
            let mut c = lock(&c);
            c.arm = q.try_into().ok();
            c.any = Some(StdInstant::now());
        }
    })?;
    let c = Arc::clone(&cmds);
    let _head = node.subscribe(&t.head_command, move |m: msg::JointTrajectory| {
        if let Some(h) = by_name(&m, &HEAD_JOINTS) {
            let mut c = lock(&c);
            c.head = [h[0], h[1]];
            c.any = Some(StdInstant::now());
        }
    })?;
    let c = Arc::clone(&cmds);
    let _gripper = node.subscribe(&t.gripper_command, move |m: msg::JointTrajectory| {
        if let Some(g) = by_name(&m, &[HAND_JOINT]) {
            lock(&c).gripper = Some(if g[0] > 0.0 { Gripper::Open } else { Gripper::Close });
        }
    })?;

    let mut world = NavWorld::new(cfg, level, a.seed);
    let period = Duration::from_micros(33_333);
    let started = StdInstant::now();
    // Subscribers registered before the simulator (a recorder) connect before anything moves.
    for ok in [
        robot.joints.wait_for_registered(Duration::from_secs(3)),
        robot.odom.wait_for_registered(Duration::from_secs(3)),
        robot.depth.wait_for_registered(Duration::from_secs(3)),
        robot.info.wait_for_registered(Duration::from_secs(3)),
    ] {
        if !ok {
            eprintln!("sim-ros: a registered subscriber did not connect within 3 s");
        }
    }
    // The robot stands in episode 0's room until the controller sends its first twist.
    eprintln!("sim-ros: waiting for a controller on {}", t.command_velocity);
    let mut k = 0u64;
    while lock(&cmds).twist.is_none() {
        if started.elapsed().as_secs_f64() > a.idle_timeout {
            bail!("no command for {} s: is ramm deploy running on this master?", a.idle_timeout);
        }
        let head = lock(&cmds).head;
        robot.publish(
            &mut world,
            head,
            k.is_multiple_of(u64::from(ramm_core::obs::DEPTH_EVERY_TICKS)),
        );
        k += 1;
        std::thread::sleep(period);
    }
    let mut outcomes = Vec::new();
    eprintln!(
        "sim-ros: {} episodes of seed {} at level {level}, {} camera",
        a.episodes,
        a.seed,
        camera.name()
    );
    for ep in 0..a.episodes {
        world.reset(ep);
        // The goal of this episode in the odometry frame, then the episode start.
        let odom = world.odometry();
        let ramm_core::obs::TaskInput::Navigation { ee_target: g } = world.task_input() else {
            bail!("not a navigation task");
        };
        let goal = crate::deploy::base_to_odom(g, &odom);
        robot.goal.publish(&PointStamped {
            header: msg::Header::new(Time::now(), "odom"),
            point: goal.map(f64::from),
        });
        robot.start.publish(&Empty);
        let mut next = StdInstant::now();
        let mut k = 0u64;
        loop {
            let head = lock(&cmds).head;
            robot.publish(
                &mut world,
                head,
                k.is_multiple_of(u64::from(ramm_core::obs::DEPTH_EVERY_TICKS)),
            );
            if world.done() {
                break;
            }
            next += period;
            std::thread::sleep(next.saturating_duration_since(StdInstant::now()));
            let (twist, arm, gripper, any) = {
                let c = lock(&cmds);
                let fresh = c.twist.filter(|(_, t)| t.elapsed() < Duration::from_millis(100));
                (fresh.map_or([0.0; 3], |(v, _)| v), c.arm, c.gripper, c.any)
            };
            if any.is_none_or(|t| t.elapsed().as_secs_f64() > a.idle_timeout) {
                bail!(
                    "no command for {} s: is ramm deploy running on this master?",
                    a.idle_timeout
                );
            }
            // Before the controller's first arm command the arm holds where it is.
            let q = arm.unwrap_or_else(|| world.joint_state().position.to_array());
            let sp = Setpoint {
                base_twist: twist,
                arm_targets: q,
                gripper: gripper.unwrap_or(Gripper::Hold),
            };
            world.advance(&sp);
            k += 1;
        }
        let o = world.outcome();
        eprintln!("sim-ros: episode {ep}: {o:?} after {} steps", world.steps());
        outcomes.push(o);
    }
    let over_ros = success_count(&outcomes);
    println!("sim-ros: {} of {} episodes succeeded over ROS", over_ros, a.episodes);
    if let Some(r) = reference {
        let here = success_count(&r);
        let same = r.iter().zip(&outcomes).filter(|(a, b)| a == b).count();
        println!("sim-ros: {here} of {} succeeded in-process (margin {})", a.episodes, a.margin);
        println!(
            "sim-ros: {same} of {} episodes ended the same way over ROS and in-process",
            a.episodes
        );
        if over_ros.abs_diff(here) > a.margin {
            bail!("over ROS {over_ros} successes, in-process {here}: more than {} apart", a.margin);
        }
    }
    Ok(())
}
