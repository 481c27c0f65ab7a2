//! A `ramm deploy` session in a ROS bag, and `ramm replay-bag`: the session's recorded sensor
//! messages through the controller again, offline, with identical commands.
//!
//! Every tick `ramm deploy` publishes a [`TickTrace`] on `/ramm/tick` (`std_msgs/String`): the
//! runner's time, which joint state, odometry and depth frame it used (their header stamps, and
//! their stamps on the runner's clock), the goal in the base frame, β, the episode start, the
//! e-stop input, a poll error and the twist it sent. `rosbag record` of those ticks and of the
//! robot's topics holds everything the controller saw; the replay looks each sample up by its
//! header stamp, converts it with the backend's own functions (joint picking, quaternion → yaw,
//! the depth reprojection), steps a fresh `ControlLoop → Cycle → Safety` on a mock robot at the
//! recorded times, and compares every tick's twist bit for bit. Record from before
//! `ramm deploy` starts: the controller's state (memory, rate limits, the β rule) builds up
//! from the first tick.
//!
//! ```sh
//! rosbag record -O session.bag /ramm/tick /hsrb/joint_states /hsrb/odom /hsrb/command_velocity \
//!     /hsrb/head_rgbd_sensor/depth_registered/image /hsrb/head_rgbd_sensor/depth_registered/camera_info
//! ramm replay-bag --bag session.bag --weights <the blob ramm deploy ran>
//! ```

use anyhow::{Context, Result, bail};
use ramm_core::camera::Camera;
use ramm_core::obs::{DEPTH_LEN, TaskInput};
use ramm_hal::cycle::{Cycle, TickInput};
use ramm_hal::error::ErrorKind;
use ramm_hal::mock::{MockRobot, Recorded};
use ramm_hal::ros::bag::Bag;
use ramm_hal::ros::hsr::{Topics, depth_of, odometry_of, pick_joints};
use ramm_hal::ros::msg::{self, Message};
use ramm_hal::ros::wire::{Reader, Time};
use ramm_hal::safety::SafetyConfig;
use ramm_hal::types::Stamped;
use ramm_hal::units::Instant;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The trace topic.
pub const TICK_TOPIC: &str = "/ramm/tick";

/// A sample a tick used: its header stamp and its stamp on the runner's clock (µs).
pub type Used = Option<(Time, u64)>;

/// One tick of `ramm deploy`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickTrace {
    /// The runner's tick index.
    pub k: u64,
    /// The runner's time (µs).
    pub now_us: u64,
    /// The joint state, odometry and depth frame used.
    pub used: [Used; 3],
    /// The goal in the base frame (`None`: no goal, the robot held).
    pub goal: Option<[f32; 3]>,
    /// β requested.
    pub beta: f32,
    /// The tick started an episode.
    pub start: bool,
    /// The e-stop input.
    pub estop: bool,
    /// The poll's error, if it failed.
    pub poll_error: Option<ErrorKind>,
    /// The twist sent.
    pub twist: [f32; 3],
}

fn hex(v: f32) -> String {
    format!("{:08x}", v.to_bits())
}

fn unhex(s: &str) -> Option<f32> {
    u32::from_str_radix(s, 16).ok().map(f32::from_bits)
}

const KINDS: [(ErrorKind, &str); 4] = [
    (ErrorKind::Other, "other"),
    (ErrorKind::Unsupported, "unsupported"),
    (ErrorKind::Timeout, "timeout"),
    (ErrorKind::Stale, "stale"),
];

impl TickTrace {
    /// The `key=value` line published on [`TICK_TOPIC`] (floats as their bits, in hex).
    pub fn encode(&self) -> String {
        let used =
            |u: Used| u.map_or("-".into(), |(t, us)| format!("{}.{:09}@{us}", t.sec, t.nsec));
        let goal =
            self.goal.map_or("-".into(), |g| format!("{},{},{}", hex(g[0]), hex(g[1]), hex(g[2])));
        let err = self
            .poll_error
            .map_or("-", |e| KINDS.iter().find(|(k, _)| *k == e).map_or("other", |(_, n)| n));
        format!(
            "k={} now={} j={} o={} d={} goal={goal} beta={} start={} estop={} err={err} twist={},{},{}",
            self.k,
            self.now_us,
            used(self.used[0]),
            used(self.used[1]),
            used(self.used[2]),
            hex(self.beta),
            u8::from(self.start),
            u8::from(self.estop),
            hex(self.twist[0]),
            hex(self.twist[1]),
            hex(self.twist[2]),
        )
    }

    /// The trace of a line written by [`TickTrace::encode`].
    pub fn parse(line: &str) -> Option<TickTrace> {
        let f: BTreeMap<&str, &str> =
            line.split_whitespace().filter_map(|kv| kv.split_once('=')).collect();
        let used = |k: &str| -> Option<Used> {
            let v = *f.get(k)?;
            if v == "-" {
                return Some(None);
            }
            let (t, us) = v.split_once('@')?;
            let (sec, nsec) = t.split_once('.')?;
            Some(Some((
                Time { sec: sec.parse().ok()?, nsec: nsec.parse().ok()? },
                us.parse().ok()?,
            )))
        };
        let three = |v: &str| -> Option<[f32; 3]> {
            let mut it = v.split(',').map(unhex);
            Some([it.next()??, it.next()??, it.next()??])
        };
        let goal = match *f.get("goal")? {
            "-" => None,
            g => Some(three(g)?),
        };
        let poll_error = match *f.get("err")? {
            "-" => None,
            e => Some(KINDS.iter().find(|(_, n)| *n == e).map_or(ErrorKind::Other, |(k, _)| *k)),
        };
        Some(TickTrace {
            k: f.get("k")?.parse().ok()?,
            now_us: f.get("now")?.parse().ok()?,
            used: [used("j")?, used("o")?, used("d")?],
            goal,
            beta: unhex(f.get("beta")?)?,
            start: *f.get("start")? == "1",
            estop: *f.get("estop")? == "1",
            poll_error,
            twist: three(f.get("twist")?)?,
        })
    }
}

/// Arguments of `ramm replay-bag`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The bag (`rosbag record` of `/ramm/tick` and the robot's topics, from before
    /// `ramm deploy` started).
    #[arg(long)]
    bag: PathBuf,
    /// The weights `ramm deploy` ran.
    #[arg(long, default_value = "weights/blobs/nav-student-cpu.rmw")]
    weights: PathBuf,
    /// The depth range `ramm deploy` ran with (`lo,hi`; default the Xtion's 0.5,9.2).
    #[arg(long, value_parser = crate::deploy::parse_range)]
    depth_range: Option<(f32, f32)>,
}

/// A message's header stamp (the first fields of every stamped message).
fn header_stamp(data: &[u8]) -> Option<Time> {
    let mut r = Reader::new(data);
    r.u32().ok()?;
    r.time().ok()
}

pub fn main(a: &Args) -> Result<()> {
    let bag = Bag::open(&a.bag).with_context(|| a.bag.display().to_string())?;
    let policy = ramm_host::policy_file::PolicyFile::load("replay", &a.weights)?;
    let t = Topics::default();
    fn by_stamp<'b>(bag: &'b Bag, topic: &'b str) -> BTreeMap<Time, &'b [u8]> {
        bag.on(topic)
            .filter_map(|(_, m)| Some((header_stamp(&m.data)?, m.data.as_slice())))
            .collect()
    }
    let joints = by_stamp(&bag, &t.joint_states);
    let odom = by_stamp(&bag, &t.odom);
    let images = by_stamp(&bag, &t.depth_image);
    let infos = by_stamp(&bag, &t.camera_info);
    let mut ticks = Vec::new();
    // The node that traced the ticks sent the twists.
    let deploy_node =
        bag.on(TICK_TOPIC).next().map(|(c, _)| c.callerid.clone()).unwrap_or_default();
    for (_, m) in bag.on(TICK_TOPIC) {
        let line = msg::Text::from_bytes(&m.data).context(TICK_TOPIC)?;
        ticks.push(
            TickTrace::parse(&line.0).with_context(|| format!("{TICK_TOPIC}: {:?}", line.0))?,
        );
    }
    let Some(first) = ticks.first() else {
        bail!("{} holds no {TICK_TOPIC} messages", a.bag.display())
    };
    if first.k != 0 {
        bail!("the bag starts at tick {}: record from before ramm deploy starts", first.k);
    }
    if let Some(w) = ticks.windows(2).find(|w| w[1].k != w[0].k + 1) {
        bail!("ticks {} to {} are missing from the bag", w[0].k + 1, w[1].k - 1);
    }

    let blob = policy.blob();
    let mut buffers = ramm_host::policy_file::LoopBuffers::new(policy.spec);
    let mut ctl = crate::deploy::deployed_loop(&policy, &blob, first.beta, &mut buffers)?;
    let mut cycle = Cycle::new(SafetyConfig::HSR);
    cycle.safety_mut().reset(false);
    let mut robot = MockRobot::new();
    let to = policy.camera.camera().at_policy_size();
    let depth_range = a.depth_range.unwrap_or(Camera::XTION_RANGE);
    let mut depth = vec![0.0f32; DEPTH_LEN];
    let mut depth_id = None;
    let mut depth_stamp = Instant::ZERO;
    let missing = |what: &str, k: u64, id: Time| {
        anyhow::anyhow!("tick {k}: the {what} stamped {}.{:09} is not in the bag", id.sec, id.nsec)
    };
    let mut differ = Vec::new();
    for tr in &ticks {
        robot.joints = match tr.used[0] {
            None => None,
            Some((id, us)) => {
                let m = msg::JointState::from_bytes(
                    joints.get(&id).ok_or_else(|| missing("joint state", tr.k, id))?,
                )?;
                let j = pick_joints(&m)
                    .with_context(|| format!("tick {}: a joint state without the arm", tr.k))?;
                Some(Stamped::new(Instant::from_micros(us), j.0))
            }
        };
        robot.odom = match tr.used[1] {
            None => None,
            Some((id, us)) => {
                let m = msg::Odometry::from_bytes(
                    odom.get(&id).ok_or_else(|| missing("odometry", tr.k, id))?,
                )?;
                Some(Stamped::new(Instant::from_micros(us), odometry_of(&m)))
            }
        };
        if let Some((id, us)) = tr.used[2] {
            if depth_id != Some(id) {
                let img = msg::Image::from_bytes(
                    images.get(&id).ok_or_else(|| missing("depth image", tr.k, id))?,
                )?;
                let info =
                    infos.range(..=id).next_back().map(|(_, b)| *b).with_context(|| {
                        format!("tick {}: no camera_info before the image", tr.k)
                    })?;
                let info = msg::CameraInfo::from_bytes(info)?;
                let from =
                    Camera::from_ros(info.width, info.height, &info.k).context("camera_info")?;
                depth = depth_of(&img, &from, &to, depth_range)
                    .with_context(|| format!("tick {}", tr.k))?;
                depth_id = Some(id);
            }
            depth_stamp = Instant::from_micros(us);
        }
        robot.estop = tr.estop;
        robot.fail = tr.poll_error.map(|e| (1, e));
        let now = Instant::from_micros(tr.now_us);
        match tr.goal {
            Some(ee_target) => {
                let input = TickInput {
                    task: TaskInput::Navigation { ee_target },
                    depth: &depth,
                    depth_stamp,
                    episode_start: tr.start,
                };
                cycle.tick(now, &mut robot, &input, |f| ctl.tick(now, f, tr.beta));
            }
            None => {
                let s = cycle.sense(now, &mut robot);
                cycle.actuate(now, &mut robot, None, s.joints.as_ref());
            }
        }
        let sent = robot.log.iter().rev().find_map(|(_, r)| match r {
            Recorded::Twist(t) => Some(t.to_array()),
            _ => None,
        });
        robot.log.clear();
        if sent.map(|s| s.map(f32::to_bits)) != Some(tr.twist.map(f32::to_bits)) {
            differ.push((tr.k, sent, tr.twist));
        }
    }
    // The traced twists are what reached the robot's topic, in order.
    let recorded: Vec<[u32; 3]> = bag
        .on(&t.command_velocity)
        .filter(|(c, _)| c.callerid == deploy_node)
        .filter_map(|(_, m)| msg::Twist::from_bytes(&m.data).ok())
        .map(|m| [m.linear[0] as f32, m.linear[1] as f32, m.angular[2] as f32].map(f32::to_bits))
        .collect();
    let traced: Vec<[u32; 3]> = ticks.iter().map(|t| t.twist.map(f32::to_bits)).collect();
    let on_topic = recorded.windows(traced.len()).any(|w| w == traced.as_slice());
    println!(
        "replay-bag: {} ticks replayed ({} in episodes), {} identical twists; {} twists of ramm deploy recorded on {}, the traced ones {}",
        ticks.len(),
        ticks.iter().filter(|t| t.goal.is_some()).count(),
        ticks.len() - differ.len(),
        recorded.len(),
        t.command_velocity,
        if on_topic { "among them in order" } else { "NOT among them in order" },
    );
    for (k, got, want) in differ.iter().take(5) {
        println!("replay-bag: tick {k}: replayed {got:?}, recorded {want:?}");
    }
    if !differ.is_empty() || !on_topic {
        bail!("the replay differs from the session");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trace_line_round_trips_bit_for_bit() {
        let t = TickTrace {
            k: 41,
            now_us: 1_234_567,
            used: [
                Some((Time { sec: 17, nsec: 5 }, 1_200_000)),
                None,
                Some((Time { sec: 1, nsec: 999_999_999 }, 7)),
            ],
            goal: Some([1.5, -0.1, f32::MIN_POSITIVE]),
            beta: -0.3,
            start: true,
            estop: false,
            poll_error: Some(ErrorKind::Other),
            twist: [0.1, -0.0, 1e-30],
        };
        let back = TickTrace::parse(&t.encode()).unwrap();
        assert_eq!(back, t);
        assert_eq!(back.twist[1].to_bits(), (-0.0f32).to_bits());
        let none = TickTrace { goal: None, poll_error: None, used: [None; 3], ..t };
        assert_eq!(TickTrace::parse(&none.encode()), Some(none));
        assert_eq!(TickTrace::parse("k=1 now=2"), None);
    }
}
