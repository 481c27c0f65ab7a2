//! A scripted (privileged, hand-written, not learned) pick controller: it shows the task is
//! solvable with the simulated HSR and gives the physics a known-good trajectory to test.
//!
//! It reads the true cube pose and emits the same raw 9-D action a policy would (through the
//! task's [`Postprocessor`](ramm_core::action::Postprocessor)). Phases, each a TCP target in the
//! world with the arm in the side-grasp posture ([`super::reach`]) and the base placed so the
//! posture's TCP lands on the target:
//!
//! 1. **Clear**: open, back off to 0.12 m in front of the cube's facing side, above the cube;
//! 2. **Descend**: to the grasp height there;
//! 3. **Insert**: drive forward until the TCP is at the cube ([`GRASP_HEIGHT`] above its centre);
//! 4. **Close**: close until the grasp rule holds for 3 steps;
//! 5. **Lift**: raise the cube 6 cm;
//! 6. **Carry**: move so the cube's centre is at the goal;
//! 7. **Hold**: stay.
//!
//! A start with the hand already at the grasp point (curriculum level 0) goes straight to
//! **Close**. Base commands are a proportional law on the base pose error (body frame, capped at
//! 0.5 m/s, 0.3 m/s while carrying); arm commands are the joint errors divided by the action's
//! 0.1 scale.

use core::f32::consts::FRAC_PI_2;

use ramm_core::action::HSR;
use ramm_core::obs::{BASE_ACTIONS, PICK_ACTIONS};

use super::reach::{GRASP_HEIGHT, side_grasp_arm, tcp_in_base};
use super::task::{PickTask, base_radius};
use super::world::{Table, max_opening};
use crate::geometry::Vec3;
use crate::robot::base::wrap_angle;

/// Stand-off of the pre-grasp point from the cube centre along the approach (m).
const PREGRASP: f32 = 0.12;
/// Height of the TCP above the cube centre while clearing (m): the pads' lower edge clears the
/// cube's top.
const CLEAR_HEIGHT: f32 = 0.1;
/// How far the cube is lifted before carrying (m).
const LIFT: f32 = 0.06;
/// Clearance the controller keeps between the base and the table (m).
const BASE_MARGIN: f32 = 0.04;
/// The table guard's gain (1/s) and the clearance at which it stops the base (m).
const GUARD_GAIN: f32 = 2.5;
const GUARD_MIN: f32 = 0.01;

/// Caps the world-frame base velocity `(vx, vy)` at `(x, y)` towards the table to
/// `GUARD_GAIN · (clearance − GUARD_MIN)`: the base decelerates (at `GUARD_GAIN · v`, within its
/// acceleration limit) and stops `GUARD_MIN` short of the table.
fn table_guard(table: &Table, x: f32, y: f32, vx: f32, vy: f32) -> (f32, f32) {
    let qx = x.clamp(table.centre[0] - table.half[0], table.centre[0] + table.half[0]);
    let qy = y.clamp(table.centre[1] - table.half[1], table.centre[1] + table.half[1]);
    let (dx, dy) = (x - qx, y - qy);
    let d = (dx * dx + dy * dy).sqrt();
    let (nx, ny) = if d > 1e-6 { (dx / d, dy / d) } else { (-1.0, 0.0) };
    let toward = -(vx * nx + vy * ny);
    let cap = GUARD_GAIN * (d - base_radius() - GUARD_MIN).max(0.0);
    if toward > cap { (vx + (toward - cap) * nx, vy + (toward - cap) * ny) } else { (vx, vy) }
}

/// The controller's phase.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Back off above the pre-grasp point.
    Clear,
    /// Down to the grasp height at the pre-grasp point.
    Descend,
    /// Forward onto the cube.
    Insert,
    /// Close the gripper.
    Close,
    /// Raise the cube.
    Lift,
    /// Carry the cube to the goal.
    Carry,
    /// Hold at the goal.
    Hold,
}

/// The scripted controller's state (one per env; [`ScriptedPicker::new`] at each episode start).
#[derive(Clone, Copy, Debug)]
pub struct ScriptedPicker {
    phase: Phase,
    in_phase: u32,
    grasp_steps: u32,
    /// Base heading: chosen at the first step for the approach, again when carrying.
    heading: Option<f32>,
    /// TCP minus cube centre when the grasp closed, in the base frame.
    hold_offset: Vec3,
    /// The lift target (world TCP) once the grasp closed.
    lift_target: Vec3,
}

impl Default for ScriptedPicker {
    fn default() -> Self {
        Self::new()
    }
}

/// The base heading that faces the cube side nearest to the current heading `yaw`.
fn facing(cube_yaw: f32, yaw: f32) -> f32 {
    let k = (wrap_angle(yaw - cube_yaw) / FRAC_PI_2).round();
    wrap_angle(cube_yaw + k * FRAC_PI_2)
}

/// `v` rotated by `yaw` about z.
fn rotate(v: Vec3, yaw: f32) -> Vec3 {
    let (s, c) = yaw.sin_cos();
    Vec3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
}

/// Where the base must stand (xy, z = 0) for the side-grasp TCP to be at `target` with heading
/// `heading`.
fn base_for(target: Vec3, heading: f32) -> Vec3 {
    let off = tcp_in_base(&side_grasp_arm(target.z));
    let b = target - rotate(Vec3::new(off.x, off.y, 0.0), heading);
    Vec3::new(b.x, b.y, 0.0)
}

/// The heading nearest to `preferred`, on the way to facing the table square on (0), whose
/// base position for `target` keeps [`BASE_MARGIN`] from the table. Reach along +x shrinks with
/// the cosine of the heading, so a cube deep on the table is approached less obliquely, and
/// closing the gripper squares it to the pads.
fn clear_heading(task: &PickTask, target: Vec3, preferred: f32) -> f32 {
    let table = task.world().table();
    let r = base_radius() + BASE_MARGIN;
    (0..=20)
        .map(|k| preferred * (1.0 - k as f32 / 20.0))
        .find(|&h| {
            let b = base_for(target, h);
            !table.overlaps_disc(b.x, b.y, r)
        })
        .unwrap_or(0.0)
}

impl ScriptedPicker {
    /// At the start of an episode.
    pub const fn new() -> Self {
        Self {
            phase: Phase::Clear,
            in_phase: 0,
            grasp_steps: 0,
            heading: None,
            hold_offset: Vec3::ZERO,
            lift_target: Vec3::ZERO,
        }
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    fn enter(&mut self, phase: Phase) {
        self.phase = phase;
        self.in_phase = 0;
    }

    /// The raw action for the task's current state; advances the phase machine.
    pub fn action(&mut self, task: &PickTask) -> [f32; PICK_ACTIONS] {
        let cube = task.world().cube_pose();
        let xa = cube.rotation * Vec3::X;
        let cube_yaw = xa.y.atan2(xa.x);
        let base = *task.robot().base.planar();
        let grasp = cube.translation + Vec3::Z * GRASP_HEIGHT;
        let heading = match self.heading {
            Some(h) => h,
            None => *self.heading.insert(clear_heading(task, grasp, facing(cube_yaw, base.yaw))),
        };
        let dir = Vec3::new(heading.cos(), heading.sin(), 0.0);
        let pre = grasp - dir * PREGRASP;
        let ee = task.ee_world();
        let gap = task.world().pad_gap();
        let near = |target: Vec3, tol: f32| (ee - target).length() < tol;
        self.in_phase += 1;

        if self.phase == Phase::Clear && self.in_phase == 1 && near(grasp, 0.015) {
            self.enter(Phase::Close);
            self.in_phase = 1;
        }
        let (target, open, speed) = match self.phase {
            Phase::Clear => {
                let t = pre + Vec3::Z * CLEAR_HEIGHT;
                if near(t, 0.02) && gap > 0.9 * max_opening() {
                    self.enter(Phase::Descend);
                }
                (t, true, 0.5)
            }
            Phase::Descend => {
                if near(pre, 0.01) {
                    self.enter(Phase::Insert);
                }
                (pre, true, 0.5)
            }
            Phase::Insert => {
                if near(grasp, 0.008) {
                    self.enter(Phase::Close);
                }
                (grasp, true, 0.2)
            }
            Phase::Close => {
                self.grasp_steps = if task.grasped() { self.grasp_steps + 1 } else { 0 };
                if self.grasp_steps >= 3 || self.in_phase > 90 {
                    self.hold_offset = rotate(ee - cube.translation, -base.yaw);
                    self.lift_target = ee + Vec3::Z * LIFT;
                    self.enter(Phase::Lift);
                }
                (grasp, false, 0.2)
            }
            Phase::Lift => {
                if near(self.lift_target, 0.01) || self.in_phase > 60 {
                    let t = task.goal() + rotate(self.hold_offset, heading);
                    self.heading = Some(clear_heading(task, t, heading));
                    self.enter(Phase::Carry);
                }
                (self.lift_target, false, 0.2)
            }
            Phase::Carry | Phase::Hold => {
                let t = task.goal() + rotate(self.hold_offset, heading);
                let placed = (cube.translation - task.goal()).length() < 0.02;
                if self.phase == Phase::Carry && (placed || self.in_phase > 150) {
                    self.enter(Phase::Hold);
                }
                (t, false, 0.3)
            }
        };
        self.command(task, target, heading, open, speed)
    }

    /// The action that drives the side-grasp TCP to `target` with the base heading `heading`.
    fn command(
        &self,
        task: &PickTask,
        target: Vec3,
        heading: f32,
        open: bool,
        speed: f32,
    ) -> [f32; PICK_ACTIONS] {
        let arm = side_grasp_arm(target.z);
        let off = tcp_in_base(&arm);
        let (s, c) = heading.sin_cos();
        let want =
            Vec3::new(target.x - (c * off.x - s * off.y), target.y - (s * off.x + c * off.y), 0.0);
        let base = *task.robot().base.planar();
        let (sy, cy) = base.yaw.sin_cos();
        let (ex, ey) = (want.x - base.x, want.y - base.y);
        // World error → body frame, proportional, capped.
        let (bx, by) = (cy * ex + sy * ey, -sy * ex + cy * ey);
        let gain = 2.5;
        let (mut vx, mut vy) = (gain * bx, gain * by);
        let n = (vx * vx + vy * vy).sqrt();
        if n > speed {
            vx *= speed / n;
            vy *= speed / n;
        }
        // Near the table, the speed towards it is capped in proportion to the clearance left
        // (the base slides around the table's corners instead of clipping them).
        let table = task.world().table();
        let (wx, wy) = table_guard(table, base.x, base.y, cy * vx - sy * vy, sy * vx + cy * vy);
        let (vx, vy) = (cy * wx + sy * wy, -sy * wx + cy * wy);
        let wz = 2.5 * wrap_angle(heading - base.yaw);
        let mut a = [0.0f32; PICK_ACTIONS];
        let twist = [vx, vy, wz];
        for i in 0..BASE_ACTIONS {
            a[i] = (twist[i] / HSR.base_scale[i]).clamp(-1.0, 1.0);
        }
        let q = task.robot().arm.positions();
        for j in 0..arm.len() {
            a[BASE_ACTIONS + j] = ((arm[j] - q[j]) / HSR.arm_scale).clamp(-1.0, 1.0);
        }
        a[PICK_ACTIONS - 1] = if open { 1.0 } else { -1.0 };
        a
    }
}
