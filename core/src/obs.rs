//! Observation layouts: the one definition of what the policy sees, used by the simulator, the
//! trainer and the robot.
//!
//! From the paper's observation table. Every policy observation is a flat `f32` vector laid out as
//! `[proprio | image]`: the *proprio* part (robot state, task state, β and — for the teacher — the
//! privileged extras) goes through the frozen observation normaliser and into the LSTM next to the
//! encoder features; the *image* part (the teacher's 11×11 height scan or the student's 87×58
//! depth image) goes, un-normalised, into the convolutional encoder.
//!
//! | group | navigation | pick |
//! |---|---|---|
//! | student proprio | 45 | 49 |
//! | teacher proprio (student + privileged) | 47 | 50 |
//! | teacher obs (+ scan 121) | 168 | 171 |
//! | student obs (+ depth 5046) | 5091 | 5095 |
//! | critic (no β, no noise, true positions, scan) | 167 | 170 |
//!
//! Navigation matches the paper's 168 / 5091 exactly. Pick is one wider than the paper's
//! 170 / 5094: the paper's action has 9 components (twist 3, arm 5, gripper 1) and we feed all 9
//! back as the previous action; the paper's count implies an 8-wide slot, which its text does not
//! explain.
//!
//! Frames: positions and poses are in the robot base frame, poses are `[x, y, z, qw, qx, qy, qz]`;
//! the base pose is the odometry pose of the base in the episode's start frame.

/// A named, contiguous range of a flat observation vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Span {
    /// First index.
    pub start: usize,
    /// Number of elements.
    pub len: usize,
}

impl Span {
    /// A span of `len` elements starting at `start`.
    pub const fn new(start: usize, len: usize) -> Self {
        Self { start, len }
    }
    /// One past the last index.
    pub const fn end(&self) -> usize {
        self.start + self.len
    }
    /// The span as a range, for slicing with `get`.
    pub const fn range(&self) -> core::ops::Range<usize> {
        self.start..self.end()
    }
    /// The span that directly follows this one.
    const fn then(&self, len: usize) -> Span {
        Span::new(self.end(), len)
    }
}

/// A named field of an observation layout (for documentation, plots and export manifests).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Field {
    /// Field name, stable across versions.
    pub name: &'static str,
    /// Where the field sits in the flat vector.
    pub span: Span,
}

/// Number of arm joints in the observation and action (lift, flex, roll, wrist flex, wrist roll).
pub const ARM_JOINTS: usize = 5;
/// Base twist action components `(vx, vy, wz)`.
pub const BASE_ACTIONS: usize = 3;
/// Navigation action width: base twist + 5 arm joint targets.
pub const NAV_ACTIONS: usize = BASE_ACTIONS + ARM_JOINTS;
/// Pick action width: navigation's plus the gripper open/close.
pub const PICK_ACTIONS: usize = NAV_ACTIONS + 1;

/// Depth image width in pixels.
pub const DEPTH_W: usize = 87;
/// Depth image height in pixels.
pub const DEPTH_H: usize = 58;
/// Pixels in one depth image, row-major (`row * DEPTH_W + col`).
pub const DEPTH_LEN: usize = DEPTH_W * DEPTH_H;
/// Control ticks per depth frame: the camera runs at 10 Hz, the control loop at 30 Hz (the
/// simulator renders a new image every this many steps; between frames the last one is seen
/// again).
pub const DEPTH_EVERY_TICKS: u32 = 3;
/// Nearest valid z-depth in metres; readings are clipped to `[DEPTH_MIN, DEPTH_MAX]`.
pub const DEPTH_MIN: f32 = 0.1;
/// Farthest valid z-depth in metres; a missing return (NaN) is read as this.
pub const DEPTH_MAX: f32 = 10.0;

/// Height-scan grid side (rays per side); the scan is `SCAN_SIDE × SCAN_SIDE`.
pub const SCAN_SIDE: usize = 11;
/// Height-scan rays.
pub const SCAN_LEN: usize = SCAN_SIDE * SCAN_SIDE;
/// Height-scan ray spacing in metres.
pub const SCAN_SPACING: f32 = 0.16;
/// Distance of the scan grid centre ahead of the base, in metres.
pub const SCAN_AHEAD: f32 = 0.8;

/// ε of the frozen observation normaliser `(x − mean) / (std + ε)` (rsl_rl's value).
pub const NORM_EPS: f32 = 1e-2;

/// Fields every actor observation starts with (the robot state `s_robot`).
pub mod common {
    use super::Span;
    /// Base pose `[x, y, z, qw, qx, qy, qz]` from odometry.
    pub const BASE_POSE: Span = Span::new(0, 7);
    /// Base twist `[vx, vy, vz, wx, wy, wz]` in the base frame.
    pub const BASE_VEL: Span = BASE_POSE.then(6);
    /// Arm joint positions (noisy in actor observations).
    pub const JOINT_POS: Span = BASE_VEL.then(super::ARM_JOINTS);
    /// Arm joint velocities (noisy in actor observations).
    pub const JOINT_VEL: Span = JOINT_POS.then(super::ARM_JOINTS);
    /// End-effector pose in the base frame (noisy in actor observations).
    pub const EE_POSE: Span = JOINT_VEL.then(7);
    /// Length of the common robot-state block.
    pub const LEN: usize = EE_POSE.end();
}

/// Navigation layouts.
pub mod nav {
    use super::{Field, Span, common};
    /// The previous raw policy action (before scaling).
    pub const PREV_ACTION: Span = Span::new(common::LEN, super::NAV_ACTIONS);
    /// End-effector target position `g_ee` in the base frame.
    pub const EE_TARGET: Span = PREV_ACTION.then(3);
    /// `p_ee − g_ee` in the base frame.
    pub const EE_GOAL: Span = EE_TARGET.then(3);
    /// The risk parameter β (actor inputs only).
    pub const BETA: Span = EE_GOAL.then(1);
    /// Student proprio length.
    pub const STUDENT_PROPRIO: usize = BETA.end();
    /// Teacher-only: masked, noisy moving-cylinder position `[x, y]` (zero when masked).
    pub const CYLINDER_MASKED: Span = Span::new(STUDENT_PROPRIO, 2);
    /// Teacher proprio length.
    pub const TEACHER_PROPRIO: usize = CYLINDER_MASKED.end();
    /// Critic: true cylinder position `[x, y]`, after the common block and the task block (no β).
    pub const CRITIC_CYLINDER: Span = Span::new(EE_GOAL.end(), 2);
    /// Critic: height scan.
    pub const CRITIC_SCAN: Span = CRITIC_CYLINDER.then(super::SCAN_LEN);
    /// Critic observation length.
    pub const CRITIC_LEN: usize = CRITIC_SCAN.end();
    /// Teacher-actor fields, in order (the scan follows the proprio part).
    pub const TEACHER_FIELDS: &[Field] = &[
        Field { name: "base_pose", span: common::BASE_POSE },
        Field { name: "base_vel", span: common::BASE_VEL },
        Field { name: "joint_pos", span: common::JOINT_POS },
        Field { name: "joint_vel", span: common::JOINT_VEL },
        Field { name: "ee_pose", span: common::EE_POSE },
        Field { name: "prev_action", span: PREV_ACTION },
        Field { name: "ee_target", span: EE_TARGET },
        Field { name: "ee_goal", span: EE_GOAL },
        Field { name: "beta", span: BETA },
        Field { name: "cylinder_masked", span: CYLINDER_MASKED },
        Field { name: "height_scan", span: Span::new(TEACHER_PROPRIO, super::SCAN_LEN) },
    ];
}

/// Pick layouts.
pub mod pick {
    use super::{Span, common};
    /// The previous raw policy action (before scaling), gripper included.
    pub const PREV_ACTION: Span = Span::new(common::LEN, super::PICK_ACTIONS);
    /// Object goal position `g_obj` in the base frame.
    pub const OBJ_TARGET: Span = PREV_ACTION.then(3);
    /// Masked, noisy object position (zero when not visible).
    pub const OBJ_MASKED: Span = OBJ_TARGET.then(3);
    /// 1 when the object is in the camera's view, else 0.
    pub const OBJ_VISIBLE: Span = OBJ_MASKED.then(1);
    /// `‖p_ee − p_obj‖`.
    pub const EE_OBJ_DIST: Span = OBJ_VISIBLE.then(1);
    /// `‖p_obj − g_obj‖`.
    pub const OBJ_GOAL_DIST: Span = EE_OBJ_DIST.then(1);
    /// The risk parameter β (actor inputs only).
    pub const BETA: Span = OBJ_GOAL_DIST.then(1);
    /// Student proprio length.
    pub const STUDENT_PROPRIO: usize = BETA.end();
    /// Teacher-only: the grasp indicator.
    pub const GRASP: Span = Span::new(STUDENT_PROPRIO, 1);
    /// Teacher proprio length.
    pub const TEACHER_PROPRIO: usize = GRASP.end();
    /// Critic observation length: the common block, the object block with the *true* object
    /// position (same spans as the actor, no noise, no mask), the grasp flag, the scan; no β.
    pub const CRITIC_LEN: usize = OBJ_GOAL_DIST.end() + 1 + super::SCAN_LEN;
}

/// The task a policy solves — the one task type of the project: the host's configs, summaries
/// and command line name it by [`Task::name`] (`nav`, `pick`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Task {
    /// Reach a 3-D end-effector target while avoiding static obstacles and a moving cylinder.
    #[serde(rename = "nav")]
    Navigation,
    /// Grasp a cube from a table and carry it to a goal.
    #[serde(rename = "pick")]
    Pick,
}

impl Task {
    /// Both tasks.
    pub const ALL: [Task; 2] = [Task::Navigation, Task::Pick];

    /// The task's short name: `nav` or `pick` (configs, summaries, the command line).
    pub const fn name(self) -> &'static str {
        match self {
            Task::Navigation => "nav",
            Task::Pick => "pick",
        }
    }

    /// The task of a short name ([`Task::name`]).
    pub fn from_name(name: &str) -> Option<Task> {
        Task::ALL.into_iter().find(|t| t.name() == name)
    }
}

/// Which observations a policy sees.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// Privileged height scan (and cylinder / grasp extras); trained with DPPO in simulation.
    Teacher,
    /// Egocentric depth image; distilled from the teacher; the policy that runs on the robot.
    Student,
}

/// Action width of a task.
pub const fn action_len(task: Task) -> usize {
    match task {
        Task::Navigation => NAV_ACTIONS,
        Task::Pick => PICK_ACTIONS,
    }
}

/// The image a policy's encoder consumes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Image {
    /// The 11×11 height scan (teacher).
    HeightScan,
    /// The 87×58 depth image (student).
    Depth,
}

impl Image {
    /// `(height, width)` of the image.
    pub const fn dims(self) -> (usize, usize) {
        match self {
            Image::HeightScan => (SCAN_SIDE, SCAN_SIDE),
            Image::Depth => (DEPTH_H, DEPTH_W),
        }
    }
    /// Number of values.
    #[allow(clippy::len_without_is_empty)] // an image is never empty
    pub const fn len(self) -> usize {
        let (h, w) = self.dims();
        h * w
    }
}

/// Length of the proprio (normalised) part of an actor observation.
pub const fn proprio_len(task: Task, role: Role) -> usize {
    match (task, role) {
        (Task::Navigation, Role::Student) => nav::STUDENT_PROPRIO,
        (Task::Navigation, Role::Teacher) => nav::TEACHER_PROPRIO,
        (Task::Pick, Role::Student) => pick::STUDENT_PROPRIO,
        (Task::Pick, Role::Teacher) => pick::TEACHER_PROPRIO,
    }
}

/// The image of a role.
pub const fn image(role: Role) -> Image {
    match role {
        Role::Teacher => Image::HeightScan,
        Role::Student => Image::Depth,
    }
}

/// Index of β in an actor observation of `task` (same for teacher and student).
pub const fn beta_index(task: Task) -> usize {
    match task {
        Task::Navigation => nav::BETA.start,
        Task::Pick => pick::BETA.start,
    }
}

/// Full actor observation length (proprio + image).
pub const fn obs_len(task: Task, role: Role) -> usize {
    proprio_len(task, role) + image(role).len()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A task's name reads back as the task, in code and in JSON; nothing else is a task.
    #[test]
    #[allow(clippy::unwrap_used, clippy::indexing_slicing)]
    fn task_names_round_trip() {
        for t in Task::ALL {
            assert_eq!(Task::from_name(t.name()), Some(t));
            let mut buf = [0u8; 16];
            let n = serde_json_core::to_slice(&t, &mut buf).unwrap();
            assert_eq!((buf[0], &buf[1..n - 1], buf[n - 1]), (b'"', t.name().as_bytes(), b'"'));
            assert_eq!(serde_json_core::from_slice::<Task>(&buf[..n]).unwrap().0, t);
        }
        assert_eq!(Task::from_name("Navigation"), None);
        assert!(serde_json_core::from_slice::<Task>(b"\"Navigation\"").is_err());
    }

    /// The sizes the paper's observation table implies: 45/168/5091 and 48/170/5094.
    #[test]
    fn layout_sizes_match_the_paper() {
        assert_eq!(proprio_len(Task::Navigation, Role::Student), 45);
        assert_eq!(obs_len(Task::Navigation, Role::Teacher), 168);
        assert_eq!(obs_len(Task::Navigation, Role::Student), 5091);
        assert_eq!(proprio_len(Task::Pick, Role::Student), 49);
        assert_eq!(obs_len(Task::Pick, Role::Teacher), 171);
        assert_eq!(obs_len(Task::Pick, Role::Student), 5095);
        assert_eq!(nav::CRITIC_LEN, 167);
        assert_eq!(pick::CRITIC_LEN, 170);
    }

    #[test]
    fn teacher_fields_tile_the_observation() {
        let mut next = 0;
        for f in nav::TEACHER_FIELDS {
            assert_eq!(f.span.start, next, "{} does not follow its predecessor", f.name);
            next = f.span.end();
        }
        assert_eq!(next, obs_len(Task::Navigation, Role::Teacher));
    }
}

/// The measured robot state `s_robot` (base frame; see the module docs for conventions).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RobotState {
    /// Base pose `[x, y, z, qw, qx, qy, qz]` from odometry.
    pub base_pose: [f32; 7],
    /// Base twist `[vx, vy, vz, wx, wy, wz]`.
    pub base_vel: [f32; 6],
    /// Arm joint positions.
    pub joint_pos: [f32; ARM_JOINTS],
    /// Arm joint velocities.
    pub joint_vel: [f32; ARM_JOINTS],
    /// End-effector pose in the base frame.
    pub ee_pose: [f32; 7],
}

impl RobotState {
    /// Whether every value is finite.
    pub fn is_finite(&self) -> bool {
        self.base_pose
            .iter()
            .chain(&self.base_vel)
            .chain(&self.joint_pos)
            .chain(&self.joint_vel)
            .chain(&self.ee_pose)
            .all(|x| x.is_finite())
    }

    /// End-effector position.
    pub fn ee_position(&self) -> [f32; 3] {
        let [x, y, z, ..] = self.ee_pose;
        [x, y, z]
    }
}

/// The operator's / planner's task input.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TaskInput {
    /// Navigation: the 3-D end-effector target in the base frame.
    Navigation {
        /// `g_ee`.
        ee_target: [f32; 3],
    },
    /// Pick: the object goal and the perceived object.
    Pick {
        /// `g_obj`.
        obj_target: [f32; 3],
        /// Perceived object position (ignored, and written as zero, when not visible).
        obj_position: [f32; 3],
        /// Whether the object is perceived.
        obj_visible: bool,
    },
}

impl TaskInput {
    /// The task.
    pub fn task(&self) -> Task {
        match self {
            TaskInput::Navigation { .. } => Task::Navigation,
            TaskInput::Pick { .. } => Task::Pick,
        }
    }
    /// Whether every value is finite.
    pub fn is_finite(&self) -> bool {
        match self {
            TaskInput::Navigation { ee_target } => ee_target.iter().all(|x| x.is_finite()),
            TaskInput::Pick { obj_target, obj_position, obj_visible } => {
                obj_target.iter().all(|x| x.is_finite())
                    && (!obj_visible || obj_position.iter().all(|x| x.is_finite()))
            }
        }
    }
}

fn put(out: &mut [f32], span: Span, values: &[f32]) {
    if let Some(dst) = out.get_mut(span.range()) {
        dst.iter_mut().zip(values).for_each(|(d, &v)| *d = v);
    }
}

fn dist(a: [f32; 3], b: [f32; 3]) -> f32 {
    let [dx, dy, dz] = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    libm::sqrtf(dx * dx + dy * dy + dz * dz)
}

/// Writes the *student* proprio block of `task.task()` into `out[..proprio_len(task, Student)]`:
/// robot state, previous raw action, task block, β. The teacher's privileged extras follow the
/// student block and are written by the simulator ([`nav::CYLINDER_MASKED`], [`pick::GRASP`]).
///
/// `prev_action` holds the previous raw action (8 or 9 values; missing ones read as 0).
///
/// # Errors
/// [`crate::nn::ShapeError`] if `out` is shorter than the student proprio block.
pub fn write_student_proprio(
    robot: &RobotState,
    prev_action: &[f32],
    task: &TaskInput,
    beta: f32,
    out: &mut [f32],
) -> Result<(), crate::nn::ShapeError> {
    let t = task.task();
    let need = proprio_len(t, Role::Student);
    if out.len() < need {
        return Err(crate::nn::ShapeError {
            what: "proprio block",
            expected: need,
            found: out.len(),
        });
    }
    put(out, common::BASE_POSE, &robot.base_pose);
    put(out, common::BASE_VEL, &robot.base_vel);
    put(out, common::JOINT_POS, &robot.joint_pos);
    put(out, common::JOINT_VEL, &robot.joint_vel);
    put(out, common::EE_POSE, &robot.ee_pose);
    let prev_span = match t {
        Task::Navigation => nav::PREV_ACTION,
        Task::Pick => pick::PREV_ACTION,
    };
    if let Some(dst) = out.get_mut(prev_span.range()) {
        for (i, d) in dst.iter_mut().enumerate() {
            *d = prev_action.get(i).copied().unwrap_or(0.0);
        }
    }
    let ee = robot.ee_position();
    match *task {
        TaskInput::Navigation { ee_target } => {
            put(out, nav::EE_TARGET, &ee_target);
            let g = [ee[0] - ee_target[0], ee[1] - ee_target[1], ee[2] - ee_target[2]];
            put(out, nav::EE_GOAL, &g);
            put(out, nav::BETA, &[beta]);
        }
        TaskInput::Pick { obj_target, obj_position, obj_visible } => {
            let obj = if obj_visible { obj_position } else { [0.0; 3] };
            put(out, pick::OBJ_TARGET, &obj_target);
            put(out, pick::OBJ_MASKED, &obj);
            put(out, pick::OBJ_VISIBLE, &[if obj_visible { 1.0 } else { 0.0 }]);
            put(out, pick::EE_OBJ_DIST, &[if obj_visible { dist(ee, obj) } else { 0.0 }]);
            put(out, pick::OBJ_GOAL_DIST, &[if obj_visible { dist(obj, obj_target) } else { 0.0 }]);
            put(out, pick::BETA, &[beta]);
        }
    }
    Ok(())
}
