//! [`RosHsr`]: the HSR-B through its ROS 1 interface, as the HAL's device traits.
//!
//! | trait | ROS | rule |
//! |---|---|---|
//! | `BaseDrive` | `geometry_msgs/Twist` on [`Topics::command_velocity`] | every tick; the base stops by itself after its `command_timeout` |
//! | `ArmDrive` | `trajectory_msgs/JointTrajectory` on [`Topics::arm_command`] | one point, the five arm joints by name, reached [`HsrRosConfig::arm_time_from_start`] later; each tick's trajectory replaces the last |
//! | `GripperDrive` | `JointTrajectory` of `hand_motor_joint` on [`Topics::gripper_command`] | sent when the command changes; `Hold` sends nothing |
//! | `JointSensor` | `sensor_msgs/JointState` on [`Topics::joint_states`] | the five arm joints and the hand picked by name; a message missing one is dropped and counted; no velocities: zero |
//! | `OdometrySensor` | `nav_msgs/Odometry` on [`Topics::odom`] | quaternion → yaw; the body twist as published |
//! | `DepthCamera` | `sensor_msgs/Image` (`32FC1` m, `16UC1`/`mono16` mm) + `CameraInfo` | reprojected into [`HsrRosConfig::policy_camera`] by [`ramm_core::camera::reproject`] on the reader thread |
//! | `EStop` | `std_msgs/Bool` on [`Topics::runstop`] and [`Topics::bumpers`] | engaged while pressed, and while the run-stop topic is silent for [`HsrRosConfig::runstop_timeout`] (an unknown run-stop is an engaged one) |
//! | `Poll` | — | takes the latest samples; an error once the master has not answered for [`HsrRosConfig::master_timeout`] |
//!
//! **Stamps.** A sample's stamp on the runner's clock is the `now` of the poll that took it,
//! less the time since it arrived, less its age at arrival (the wall clock then minus its
//! header stamp). A sample stamped long ago is therefore old on the runner's clock too, and the
//! controller's staleness rules stop the robot on it. A header stamp in the future counts as
//! age zero and is counted; a zero stamp (no stamp) counts as age zero and is counted.

use super::msg;
use super::node::{Node, NodeConfig, NodeError, Publisher, Subscription};
use super::wire::Time;
use crate::device::{
    ArmDrive, BaseDrive, DepthCamera, EStop, GripperDrive, JointSensor, OdometrySensor, Poll,
};
use crate::error::{Error, ErrorKind, ErrorType};
use crate::types::{ArmPose, ArmRates, JointState, Odometry, Stamped, Twist, wrap_angle};
use crate::units::{Duration, Instant, Metres, MetresPerSecond, Radians, RadiansPerSecond};
use ramm_core::action::Gripper;
use ramm_core::camera::{self, Camera, DepthImage};
use ramm_core::obs::{ARM_JOINTS, DEPTH_LEN};
use std::string::{String, ToString};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Instant as StdInstant;
use std::vec;
use std::vec::Vec;

/// The topics, HSR-B's names by default (`hsrb_interface`'s).
#[derive(Clone, Debug, PartialEq)]
pub struct Topics {
    /// Base twist command.
    pub command_velocity: String,
    /// Arm trajectory command.
    pub arm_command: String,
    /// Head trajectory command.
    pub head_command: String,
    /// Gripper trajectory command.
    pub gripper_command: String,
    /// Joint states (arm, head, hand).
    pub joint_states: String,
    /// Wheel odometry.
    pub odom: String,
    /// The head depth image.
    pub depth_image: String,
    /// Its camera model.
    pub camera_info: String,
    /// The run-stop button (`true`: pressed).
    pub runstop: String,
    /// Bumpers (`true`: in contact).
    pub bumpers: Vec<String>,
}

impl Default for Topics {
    fn default() -> Self {
        Self {
            command_velocity: "/hsrb/command_velocity".into(),
            arm_command: "/hsrb/arm_trajectory_controller/command".into(),
            head_command: "/hsrb/head_trajectory_controller/command".into(),
            gripper_command: "/hsrb/gripper_controller/command".into(),
            joint_states: "/hsrb/joint_states".into(),
            odom: "/hsrb/odom".into(),
            depth_image: "/hsrb/head_rgbd_sensor/depth_registered/image".into(),
            camera_info: "/hsrb/head_rgbd_sensor/depth_registered/camera_info".into(),
            runstop: "/hsrb/runstop_button".into(),
            bumpers: vec!["/hsrb/base_f_bumper_sensor".into(), "/hsrb/base_b_bumper_sensor".into()],
        }
    }
}

/// The arm joints in `ramm-core`'s order, as HSR-B names them.
pub const ARM_JOINT_NAMES: [&str; ARM_JOINTS] =
    ["arm_lift_joint", "arm_flex_joint", "arm_roll_joint", "wrist_flex_joint", "wrist_roll_joint"];
/// The hand's actuated joint.
pub const HAND_JOINT: &str = "hand_motor_joint";
/// The head joints.
pub const HEAD_JOINTS: [&str; 2] = ["head_pan_joint", "head_tilt_joint"];

/// Tunables of [`RosHsr`].
#[derive(Clone, Debug, PartialEq)]
pub struct HsrRosConfig {
    /// Topic names.
    pub topics: Topics,
    /// How far ahead each tick's arm point is (`time_from_start`): 0.1 s, three ticks, so that
    /// the trajectory controller interpolates over the next commands rather than stopping.
    pub arm_time_from_start: core::time::Duration,
    /// `hand_motor_joint` target of `Open` (rad; the joint's upper limit).
    pub gripper_open: f64,
    /// `hand_motor_joint` target of `Close` (rad; the lower limit: the hand's controller limits
    /// the force on the object).
    pub gripper_closed: f64,
    /// `time_from_start` of a gripper command.
    pub gripper_time: core::time::Duration,
    /// A run-stop topic silent for this long reads as engaged.
    pub runstop_timeout: Duration,
    /// A master that has not answered for this long fails `poll` (a latching fault).
    pub master_timeout: Duration,
    /// The camera the policy was trained for (87×58); images are reprojected into it.
    pub policy_camera: Camera,
    /// Readings outside this range (m) are invalid.
    pub depth_range: (f32, f32),
}

impl Default for HsrRosConfig {
    fn default() -> Self {
        Self {
            topics: Topics::default(),
            arm_time_from_start: core::time::Duration::from_millis(100),
            gripper_open: 1.24,
            gripper_closed: -0.798,
            gripper_time: core::time::Duration::from_millis(500),
            runstop_timeout: Duration::from_millis(500),
            master_timeout: Duration::from_millis(500),
            policy_camera: Camera::HSR_HEAD,
            depth_range: Camera::XTION_RANGE,
        }
    }
}

/// What went wrong with the ROS backend.
#[derive(Clone, Debug, PartialEq)]
pub enum RosError {
    /// The master has not answered for this long.
    MasterLost(Duration),
    /// The node failed (start-up, registration).
    Node(NodeError),
    /// A depth frame buffer that is not 87×58.
    FrameSize(usize),
}

impl core::fmt::Display for RosError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RosError::MasterLost(d) => {
                write!(f, "the ROS master has not answered for {} ms", d.as_micros() / 1000)
            }
            RosError::Node(e) => write!(f, "{e}"),
            RosError::FrameSize(n) => write!(f, "a depth buffer of {n} pixels, not {DEPTH_LEN}"),
        }
    }
}

impl std::error::Error for RosError {}

impl Error for RosError {
    fn kind(&self) -> ErrorKind {
        match self {
            // The graph is gone: stop and stay stopped until an operator resets.
            RosError::MasterLost(_) | RosError::Node(_) => ErrorKind::Other,
            RosError::FrameSize(_) => ErrorKind::Unsupported,
        }
    }
}

impl From<NodeError> for RosError {
    fn from(e: NodeError) -> Self {
        RosError::Node(e)
    }
}

/// Counters of [`RosHsr`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RosStats {
    /// Joint states taken.
    pub joint_states: u64,
    /// Joint states dropped for a missing joint or mismatched array lengths.
    pub incomplete_joint_states: u64,
    /// Odometry samples taken.
    pub odometry: u64,
    /// Depth frames reprojected.
    pub depth_frames: u64,
    /// Images dropped: unknown encoding, wrong size, bad intrinsics.
    pub bad_images: u64,
    /// Images dropped because no `CameraInfo` had arrived.
    pub images_without_info: u64,
    /// Samples whose header stamp lay in the future (taken as age zero).
    pub future_stamps: u64,
    /// Samples without a stamp (taken as age zero).
    pub zero_stamps: u64,
    /// Polls that found the master silent past its timeout.
    pub master_lost: u64,
}

/// A sample as it arrived: when (monotonic) and how old it was then.
#[derive(Clone, Debug)]
struct Arrived<T> {
    value: T,
    at: StdInstant,
    age: core::time::Duration,
    seq: u64,
    /// The message's header stamp (its identity in a recording).
    header: Time,
}

#[derive(Debug, Default)]
struct Inbox {
    joints: Option<Arrived<(JointState, [f32; 2])>>,
    odom: Option<Arrived<Odometry>>,
    depth: Option<Arrived<Vec<f32>>>,
    camera: Option<Camera>,
    runstop: Option<Arrived<bool>>,
    bumpers: Vec<bool>,
    stats: RosStats,
    seq: u64,
}

impl Inbox {
    /// `value` arriving now, measured at `stamp` (`None`: a message type without a stamp).
    fn arrive<T>(&mut self, value: T, stamp: Option<Time>) -> Arrived<T> {
        self.seq += 1;
        let stamp = stamp.unwrap_or_else(Time::now);
        let age = if stamp.is_zero() {
            self.stats.zero_stamps += 1;
            0.0
        } else {
            let a = Time::now().as_secs_f64() - stamp.as_secs_f64();
            if a < 0.0 {
                self.stats.future_stamps += 1;
            }
            a.max(0.0)
        };
        Arrived {
            value,
            at: StdInstant::now(),
            age: core::time::Duration::from_secs_f64(age.min(1e6)),
            seq: self.seq,
            header: stamp,
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The arm joints, hand and head of a `JointState`, or `None` when one is missing.
pub fn pick_joints(m: &msg::JointState) -> Option<(JointState, [f32; 2])> {
    let n = m.name.len();
    if m.position.len() != n || !(m.velocity.is_empty() || m.velocity.len() == n) {
        return None;
    }
    let at = |name: &str| m.name.iter().position(|x| x == name);
    let pos = |i: usize| m.position.get(i).copied().unwrap_or(f64::NAN) as f32;
    let vel = |i: usize| m.velocity.get(i).copied().unwrap_or(0.0) as f32;
    let mut q = [0.0f32; ARM_JOINTS];
    let mut qd = [0.0f32; ARM_JOINTS];
    for (k, name) in ARM_JOINT_NAMES.iter().enumerate() {
        let i = at(name)?;
        *q.get_mut(k)? = pos(i);
        *qd.get_mut(k)? = vel(i);
    }
    let h = at(HAND_JOINT)?;
    // The head is optional for control; NaN where it is not published.
    let head = HEAD_JOINTS.map(|name| at(name).map_or(f32::NAN, pos));
    Some((
        JointState {
            position: ArmPose::from_array(q),
            velocity: ArmRates::from_array(qd),
            hand: Radians(pos(h)),
            hand_velocity: RadiansPerSecond(vel(h)),
        },
        head,
    ))
}

/// Yaw of the quaternion `[x, y, z, w]` (NaN for a zero one).
pub fn yaw_of(q: [f64; 4]) -> f32 {
    let [x, y, z, w] = q;
    let n = (x * x + y * y + z * z + w * w).sqrt();
    if !(n.is_finite() && n > 0.0) {
        return f32::NAN;
    }
    let (x, y, z, w) = (x / n, y / n, z / n, w / n);
    wrap_angle(libm::atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)) as f32)
}

/// The HAL's odometry of an odometry message.
pub fn odometry_of(m: &msg::Odometry) -> Odometry {
    Odometry {
        x: Metres(m.position[0] as f32),
        y: Metres(m.position[1] as f32),
        yaw: Radians(yaw_of(m.orientation)),
        twist: Twist {
            vx: MetresPerSecond(m.twist.linear[0] as f32),
            vy: MetresPerSecond(m.twist.linear[1] as f32),
            wz: RadiansPerSecond(m.twist.angular[2] as f32),
        },
    }
}

/// Why an image was not turned into a depth frame.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ImageError {
    /// An encoding other than `32FC1`, `16UC1` or `mono16`.
    Encoding(String),
    /// Sizes that do not fit the data.
    Size,
    /// The camera model was refused.
    Camera(camera::CameraError),
}

impl core::fmt::Display for ImageError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ImageError::Encoding(e) => write!(f, "depth encoding {e:?} (32FC1, 16UC1 or mono16)"),
            ImageError::Size => f.write_str("image size, row step and data length disagree"),
            ImageError::Camera(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for ImageError {}

/// The policy's 87×58 z-depth from a ROS depth image of camera `from` (its `CameraInfo`),
/// reprojected into `to` with readings outside `range` invalid (NaN).
///
/// # Errors
/// [`ImageError`].
pub fn depth_of(
    img: &msg::Image,
    from: &Camera,
    to: &Camera,
    range: (f32, f32),
) -> Result<Vec<f32>, ImageError> {
    let (w, h) = (img.width as usize, img.height as usize);
    if w != usize::from(from.width) || h != usize::from(from.height) {
        return Err(ImageError::Size);
    }
    let bytes = match img.encoding.as_str() {
        "32FC1" => 4,
        "16UC1" | "mono16" => 2,
        e => return Err(ImageError::Encoding(e.to_string())),
    };
    let step = img.step as usize;
    if step < w * bytes || !step.is_multiple_of(bytes) || img.data.len() < step * h {
        return Err(ImageError::Size);
    }
    let be = img.is_bigendian != 0;
    let mut out = vec![0.0f32; DEPTH_LEN];
    let data = img.data.get(..step * h).unwrap_or_default();
    let r = if bytes == 4 {
        let px: Vec<f32> = data
            .chunks_exact(4)
            .map(|c| {
                let b = <[u8; 4]>::try_from(c).unwrap_or_default();
                if be { f32::from_be_bytes(b) } else { f32::from_le_bytes(b) }
            })
            .collect();
        camera::reproject(DepthImage::Metres(&px), from, step / 4, range, to, &mut out)
    } else {
        let px: Vec<u16> = data
            .chunks_exact(2)
            .map(|c| {
                let b = <[u8; 2]>::try_from(c).unwrap_or_default();
                if be { u16::from_be_bytes(b) } else { u16::from_le_bytes(b) }
            })
            .collect();
        camera::reproject(DepthImage::Millimetres(&px), from, step / 2, range, to, &mut out)
    };
    r.map_err(ImageError::Camera)?;
    Ok(out)
}

/// The HSR-B over ROS 1. See the module documentation for what each trait does.
#[derive(Debug)]
pub struct RosHsr {
    cfg: HsrRosConfig,
    inbox: Arc<Mutex<Inbox>>,
    twist: Publisher<msg::Twist>,
    arm: Publisher<msg::JointTrajectory>,
    head: Publisher<msg::JointTrajectory>,
    gripper: Publisher<msg::JointTrajectory>,
    subs: Vec<Subscription>,
    // What the last poll took, on the runner's clock.
    joints: Option<Stamped<JointState>>,
    head_pose: [f32; 2],
    odom: Option<Stamped<Odometry>>,
    depth: Option<Stamped<Vec<f32>>>,
    seen: [u64; 3],
    taken: [Option<Time>; 3],
    runstop: Option<Stamped<bool>>,
    now: Instant,
    engaged_here: bool,
    last_gripper: Option<Gripper>,
    stats: RosStats,
    // Declared last: dropped after the publishers and subscriptions.
    node: Node,
}

impl RosHsr {
    /// Starts a node with `node`, subscribes to the robot's topics and advertises its
    /// commands.
    ///
    /// # Errors
    /// [`RosError::Node`] when the master does not answer or refuses a registration.
    pub fn connect(node: NodeConfig, cfg: HsrRosConfig) -> Result<Self, RosError> {
        let node = Node::start(node)?;
        let inbox = Arc::new(Mutex::new(Inbox::default()));
        let t = &cfg.topics;
        let mut subs = Vec::new();
        let i = Arc::clone(&inbox);
        subs.push(node.subscribe(&t.joint_states, move |m: msg::JointState| {
            let mut b = lock(&i);
            match pick_joints(&m) {
                Some(j) => {
                    let a = b.arrive(j, Some(m.header.stamp));
                    b.joints = Some(a);
                }
                None => b.stats.incomplete_joint_states += 1,
            }
        })?);
        let i = Arc::clone(&inbox);
        subs.push(node.subscribe(&t.odom, move |m: msg::Odometry| {
            let mut b = lock(&i);
            let a = b.arrive(odometry_of(&m), Some(m.header.stamp));
            b.odom = Some(a);
        })?);
        let i = Arc::clone(&inbox);
        subs.push(node.subscribe(&t.camera_info, move |m: msg::CameraInfo| {
            lock(&i).camera = Camera::from_ros(m.width, m.height, &m.k).ok();
        })?);
        let i = Arc::clone(&inbox);
        let (to, range) = (cfg.policy_camera.at_policy_size(), cfg.depth_range);
        subs.push(node.subscribe(&t.depth_image, move |m: msg::Image| {
            let Some(from) = lock(&i).camera else {
                lock(&i).stats.images_without_info += 1;
                return;
            };
            // The reprojection runs outside the lock.
            let frame = depth_of(&m, &from, &to, range);
            let mut b = lock(&i);
            match frame {
                Ok(f) => {
                    let a = b.arrive(f, Some(m.header.stamp));
                    b.depth = Some(a);
                }
                Err(_) => b.stats.bad_images += 1,
            }
        })?);
        let i = Arc::clone(&inbox);
        subs.push(node.subscribe(&t.runstop, move |m: msg::Bool| {
            let mut b = lock(&i);
            let a = b.arrive(m.0, None);
            b.runstop = Some(a);
        })?);
        lock(&inbox).bumpers = vec![false; t.bumpers.len()];
        for (k, topic) in t.bumpers.iter().enumerate() {
            let i = Arc::clone(&inbox);
            subs.push(node.subscribe(topic, move |m: msg::Bool| {
                if let Some(b) = lock(&i).bumpers.get_mut(k) {
                    *b = m.0;
                }
            })?);
        }
        let twist = node.advertise(&t.command_velocity, false)?;
        let arm = node.advertise(&t.arm_command, false)?;
        let head = node.advertise(&t.head_command, true)?;
        let gripper = node.advertise(&t.gripper_command, true)?;
        Ok(Self {
            cfg,
            inbox,
            twist,
            arm,
            head,
            gripper,
            subs,
            joints: None,
            head_pose: [f32::NAN; 2],
            odom: None,
            depth: None,
            seen: [0; 3],
            taken: [None; 3],
            runstop: None,
            now: Instant::from_micros(0),
            engaged_here: false,
            last_gripper: None,
            stats: RosStats::default(),
            node,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &HsrRosConfig {
        &self.cfg
    }
    /// The node.
    pub fn node(&self) -> &Node {
        &self.node
    }
    /// Counters.
    pub fn stats(&self) -> RosStats {
        let mut s = lock(&self.inbox).stats;
        s.master_lost = self.stats.master_lost;
        s.joint_states = self.stats.joint_states;
        s.odometry = self.stats.odometry;
        s.depth_frames = self.stats.depth_frames;
        s
    }
    /// The subscriptions (joint states, odometry, camera info, depth, run-stop, bumpers).
    pub fn subscriptions(&self) -> &[Subscription] {
        &self.subs
    }
    /// Subscribers connected to each command topic (twist, arm, head, gripper).
    pub fn command_subscribers(&self) -> [usize; 4] {
        [
            self.twist.subscribers(),
            self.arm.subscribers(),
            self.head.subscribers(),
            self.gripper.subscribers(),
        ]
    }
    /// The head's `[pan, tilt]` of the last joint state taken (NaN when not published).
    pub fn head_pose(&self) -> [f32; 2] {
        self.head_pose
    }
    /// The camera model of the last `CameraInfo`.
    pub fn camera(&self) -> Option<Camera> {
        lock(&self.inbox).camera
    }

    /// Commands the head to `[pan, tilt]` (rad), reached after `within`.
    pub fn command_head(&mut self, pan_tilt: [f64; 2], within: core::time::Duration) {
        self.head.publish(&trajectory(&HEAD_JOINTS, &pan_tilt, within));
    }

    /// Releases an e-stop requested through [`EStop::engage`] (the robot's own run-stop is
    /// released on the robot).
    pub fn release(&mut self) {
        self.engaged_here = false;
    }

    /// The header stamps of the joint state, odometry and depth frame the last poll took (what
    /// identifies them in a recording of the session).
    pub fn taken(&self) -> [Option<Time>; 3] {
        self.taken
    }

    fn take<T: Clone>(
        now: Instant,
        slot: &Option<Arrived<T>>,
        seen: &mut u64,
        count: &mut u64,
    ) -> Option<Stamped<T>> {
        let a = slot.as_ref()?;
        if a.seq != *seen {
            *seen = a.seq;
            *count += 1;
        }
        let back = a.at.elapsed() + a.age;
        let back = Duration::from_micros(u64::try_from(back.as_micros()).unwrap_or(u64::MAX));
        let stamp = now.as_micros().saturating_sub(back.as_micros());
        Some(Stamped::new(Instant::from_micros(stamp), a.value.clone()))
    }
}

fn trajectory(
    names: &[&str],
    positions: &[f64],
    within: core::time::Duration,
) -> msg::JointTrajectory {
    msg::JointTrajectory {
        header: msg::Header::default(),
        joint_names: names.iter().map(|n| n.to_string()).collect(),
        points: vec![msg::JointTrajectoryPoint {
            positions: positions.to_vec(),
            time_from_start: Time { sec: within.as_secs() as u32, nsec: within.subsec_nanos() },
            ..Default::default()
        }],
    }
}

impl ErrorType for RosHsr {
    type Error = RosError;
}

impl Poll for RosHsr {
    fn poll(&mut self, now: Instant) -> Result<(), RosError> {
        self.now = now;
        let b = lock(&self.inbox);
        let [sj, so, sd] = &mut self.seen;
        if let Some(j) = Self::take(now, &b.joints, sj, &mut self.stats.joint_states) {
            self.head_pose = j.value.1;
            self.joints = Some(Stamped::new(j.stamp, j.value.0));
        }
        self.odom = Self::take(now, &b.odom, so, &mut self.stats.odometry);
        self.depth = Self::take(now, &b.depth, sd, &mut self.stats.depth_frames);
        self.runstop = Self::take(now, &b.runstop, &mut 0, &mut 0);
        self.taken = [
            b.joints.as_ref().map(|a| a.header),
            b.odom.as_ref().map(|a| a.header),
            b.depth.as_ref().map(|a| a.header),
        ];
        drop(b);
        let silent = self.node.master_silence();
        let silent = Duration::from_micros(u64::try_from(silent.as_micros()).unwrap_or(u64::MAX));
        if silent > self.cfg.master_timeout {
            self.stats.master_lost += 1;
            return Err(RosError::MasterLost(silent));
        }
        Ok(())
    }
}

impl JointSensor for RosHsr {
    fn joint_state(&mut self) -> Result<Option<Stamped<JointState>>, RosError> {
        Ok(self.joints)
    }
}

impl OdometrySensor for RosHsr {
    fn odometry(&mut self) -> Result<Option<Stamped<Odometry>>, RosError> {
        Ok(self.odom)
    }
}

impl DepthCamera for RosHsr {
    fn depth_frame(&mut self, out: &mut [f32]) -> Result<Option<Instant>, RosError> {
        if out.len() != DEPTH_LEN {
            return Err(RosError::FrameSize(out.len()));
        }
        Ok(self.depth.as_ref().map(|d| {
            out.copy_from_slice(&d.value);
            d.stamp
        }))
    }
}

impl EStop for RosHsr {
    fn engaged(&mut self) -> Result<bool, RosError> {
        let runstop = match self.runstop {
            Some(r) => r.value || self.now.saturating_since(r.stamp) > self.cfg.runstop_timeout,
            None => true,
        };
        let bumped = lock(&self.inbox).bumpers.iter().any(|&b| b);
        Ok(runstop || bumped || self.engaged_here)
    }
    fn engage(&mut self, now: Instant) -> Result<(), RosError> {
        self.engaged_here = true;
        self.set_twist(now, &Twist::ZERO)
    }
}

impl BaseDrive for RosHsr {
    fn set_twist(&mut self, _now: Instant, t: &Twist) -> Result<(), RosError> {
        let t = if self.engaged_here { Twist::ZERO } else { *t };
        self.twist.publish(&msg::Twist {
            linear: [f64::from(t.vx.0), f64::from(t.vy.0), 0.0],
            angular: [0.0, 0.0, f64::from(t.wz.0)],
        });
        Ok(())
    }
}

impl ArmDrive for RosHsr {
    fn set_arm_targets(&mut self, _now: Instant, targets: &ArmPose) -> Result<(), RosError> {
        let q = targets.to_array().map(f64::from);
        self.arm.publish(&trajectory(&ARM_JOINT_NAMES, &q, self.cfg.arm_time_from_start));
        Ok(())
    }
}

impl GripperDrive for RosHsr {
    fn set_gripper(&mut self, _now: Instant, command: Gripper) -> Result<(), RosError> {
        let target = match command {
            Gripper::Hold => return Ok(()),
            Gripper::Open => self.cfg.gripper_open,
            Gripper::Close => self.cfg.gripper_closed,
        };
        if self.last_gripper != Some(command) {
            self.last_gripper = Some(command);
            self.gripper.publish(&trajectory(&[HAND_JOINT], &[target], self.cfg.gripper_time));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_states_are_picked_by_name_and_refused_without_a_joint() {
        let mut names: Vec<String> = ["head_pan_joint", "wrist_roll_joint", "hand_motor_joint"]
            .iter()
            .chain(ARM_JOINT_NAMES.iter().take(4))
            .map(|s| s.to_string())
            .collect();
        let m = msg::JointState {
            position: (0..names.len()).map(|i| i as f64).collect(),
            name: names.clone(),
            ..Default::default()
        };
        let (j, head) = pick_joints(&m).unwrap();
        assert_eq!(j.position.to_array(), [3.0, 4.0, 5.0, 6.0, 1.0]);
        assert_eq!(j.hand.0, 2.0);
        assert_eq!(j.velocity.to_array(), [0.0; 5]);
        assert_eq!(head[0], 0.0);
        assert!(head[1].is_nan());
        names.retain(|n| n != "arm_roll_joint");
        let m =
            msg::JointState { position: vec![0.0; names.len()], name: names, ..Default::default() };
        assert!(pick_joints(&m).is_none());
        let m = msg::JointState { name: vec!["a".into()], position: vec![], ..Default::default() };
        assert!(pick_joints(&m).is_none());
    }

    #[test]
    fn yaw_comes_from_the_quaternion() {
        let h = 0.7f64;
        assert!((yaw_of([0.0, 0.0, (h / 2.0).sin(), (h / 2.0).cos()]) - 0.7).abs() < 1e-6);
        assert!(
            (yaw_of([0.0, 0.0, 2.0 * (h / 2.0).sin(), 2.0 * (h / 2.0).cos()]) - 0.7).abs() < 1e-6
        );
        assert!(yaw_of([0.0; 4]).is_nan());
    }

    fn xtion_image(encoding: &str, depth_m: f32) -> msg::Image {
        let (w, h) = (640u32, 480u32);
        let data: Vec<u8> = match encoding {
            "32FC1" => (0..w * h).flat_map(|_| depth_m.to_le_bytes()).collect(),
            _ => (0..w * h).flat_map(|_| ((depth_m * 1000.0) as u16).to_le_bytes()).collect(),
        };
        let bpp = if encoding == "32FC1" { 4 } else { 2 };
        msg::Image {
            height: h,
            width: w,
            encoding: encoding.into(),
            step: w * bpp,
            data,
            ..Default::default()
        }
    }

    #[test]
    fn xtion_images_reproject_into_the_policy_camera_and_bad_ones_are_refused() {
        let to = Camera::HSR_HEAD.at_policy_size();
        for enc in ["32FC1", "16UC1"] {
            let d =
                depth_of(&xtion_image(enc, 2.0), &Camera::XTION, &to, Camera::XTION_RANGE).unwrap();
            let valid: Vec<f32> = d.iter().copied().filter(|v| v.is_finite()).collect();
            assert!(
                !valid.is_empty() && valid.len() < DEPTH_LEN,
                "{enc}: the Xtion covers part of the view"
            );
            assert!(valid.iter().all(|&v| (v - 2.0).abs() < 1e-3), "{enc}");
        }
        // A wall at 0.3 m is inside the Xtion's minimum range: no valid pixel.
        let d =
            depth_of(&xtion_image("32FC1", 0.3), &Camera::XTION, &to, Camera::XTION_RANGE).unwrap();
        assert!(d.iter().all(|v| v.is_nan()));
        let mut bad = xtion_image("32FC1", 2.0);
        bad.encoding = "rgb8".into();
        assert!(matches!(
            depth_of(&bad, &Camera::XTION, &to, (0.5, 9.2)),
            Err(ImageError::Encoding(_))
        ));
        let mut short = xtion_image("32FC1", 2.0);
        short.data.truncate(1000);
        assert_eq!(depth_of(&short, &Camera::XTION, &to, (0.5, 9.2)), Err(ImageError::Size));
        let mut wrong = xtion_image("32FC1", 2.0);
        wrong.width = 320;
        assert_eq!(depth_of(&wrong, &Camera::XTION, &to, (0.5, 9.2)), Err(ImageError::Size));
    }
}
