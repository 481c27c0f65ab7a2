//! The base, arm and gripper models: servo law, limits, mimic, twist integration, and agreement
//! with `ramm_core`'s action post-processing.

// Joint-by-joint checks read several parallel arrays (state, target, limits) by index.
#![allow(clippy::needless_range_loop)]

use std::f32::consts::{PI, TAU};

use proptest::prelude::*;
use ramm_core::action::{Gripper, HSR, Postprocessor, Setpoint};
use ramm_core::obs::ARM_JOINTS;
use ramm_sim::robot::{
    ArmServo, Base, Hand, LinkPoses, Planar, Robot, SUBSTEP_DT, SUBSTEPS, forward, hsr,
};

const DT: f32 = SUBSTEP_DT;
/// Relative slack on a limit that the model enforces with one f32 multiply-add.
const LIMIT_SLACK: f32 = 1e-5;
/// A realised velocity `Δq/dt` also carries the rounding of `q + Δq` (|q| ≤ 4): 2 ulp / dt.
const REALISED_VEL_SLACK: f32 = 2.0 * 4.0 * f32::EPSILON / SUBSTEP_DT;
/// A realised twist change carries the rounding of `v ± Δv` (|v| ≤ 0.5): 2 ulp.
const TWIST_SLACK: f32 = 2.0 * 0.5 * f32::EPSILON;
/// Position error of a few thousand f32 pose integrations at ≤ 1 m from the origin.
const INTEGRATION_TOL_M: f32 = 2e-3;

fn substeps(seconds: f32) -> usize {
    (seconds / DT).round() as usize
}

// ------------------------------------------------------------------------------------ arm

#[test]
fn servo_converges_to_the_target() {
    let mut arm = ArmServo::new();
    arm.reset(&[0.1, -0.5, 0.0, 0.0, 0.0]);
    let target = [0.5, -2.0, 2.5, 1.0, -1.5];
    for _ in 0..substeps(4.0) {
        arm.step(&target, DT);
    }
    for j in 0..ARM_JOINTS {
        assert!((arm.positions()[j] - target[j]).abs() < 1e-4, "joint {j}: {:?}", arm.positions());
        assert!(arm.velocities()[j].abs() < 1e-3, "joint {j} still moving");
    }
}

#[test]
fn small_steps_follow_the_first_order_lag() {
    // Unsaturated: q moves by (q* − q)·dt/τ per substep, so the error decays by (1 − dt/τ).
    let mut arm = ArmServo::new();
    arm.reset(&[0.3, -1.0, 0.0, 0.0, 0.0]);
    let target = [0.301, -1.001, 0.001, 0.001, 0.001];
    let k = 1.0 - DT / hsr::ARM_TAU[0];
    for n in 1..=10 {
        arm.step(&target, DT);
        let want = 0.3 + 0.001 * (1.0 - k.powi(n));
        assert!((arm.positions()[0] - want).abs() < 1e-6, "substep {n}");
    }
}

#[test]
fn large_steps_move_at_the_velocity_limit() {
    let mut arm = ArmServo::new();
    arm.reset(&[0.0, 0.0, 0.0, 0.0, 0.0]);
    arm.step(&HSR.joint_upper, DT);
    for j in 0..ARM_JOINTS {
        let v = arm.velocities()[j];
        let vmax = HSR.joint_velocity[j];
        if HSR.joint_upper[j] > 0.0 {
            assert!((v - vmax).abs() < vmax * LIMIT_SLACK, "joint {j}: {v}");
        }
    }
}

#[test]
fn torso_mimics_half_the_lift() {
    let mut robot = Robot::new();
    let sp = Setpoint {
        base_twist: [0.0; 3],
        arm_targets: [0.69, 0.0, 0.0, 0.0, 0.0],
        gripper: Gripper::Hold,
    };
    let mut links = LinkPoses::new();
    for _ in 0..substeps(5.0) {
        robot.substep(&sp);
        let lift = robot.arm.positions()[0];
        assert_eq!(robot.arm.torso_lift(), 0.5 * lift);
        forward(&robot.joints(), &mut links);
        let z = links.get(ramm_sim::robot::Link::TorsoLift).translation.z;
        assert!((z - (0.752 + 0.5 * lift)).abs() < 1e-6);
    }
    assert!((robot.arm.torso_lift() - 0.345).abs() < 1e-4, "torso at its 0.345 m limit");
}

fn any_target() -> impl Strategy<Value = f32> {
    prop_oneof![-5.0f32..5.0, Just(f32::NAN), Just(f32::INFINITY), Just(-1e9f32)]
}

proptest! {
    #[test]
    fn arm_never_leaves_its_limits_or_exceeds_its_velocity(
        start in proptest::array::uniform5(-4.0f32..4.0),
        targets in proptest::collection::vec(proptest::array::uniform5(any_target()), 1..40),
    ) {
        let mut arm = ArmServo::new();
        arm.reset(&start);
        for t in &targets {
            for _ in 0..SUBSTEPS {
                let before = *arm.positions();
                arm.step(t, DT);
                for j in 0..ARM_JOINTS {
                    let (q, v) = (arm.positions()[j], arm.velocities()[j]);
                    prop_assert!(q >= HSR.joint_lower[j] && q <= HSR.joint_upper[j], "joint {j} at {q}");
                    prop_assert!(
                        v.abs() <= HSR.joint_velocity[j] + REALISED_VEL_SLACK,
                        "joint {j} at {v}"
                    );
                    if !t[j].is_finite() {
                        prop_assert_eq!(q, before[j], "a non-finite target holds the joint");
                    }
                }
            }
        }
    }
}

// ------------------------------------------------------------------------------------ gripper

#[test]
fn gripper_opens_and_closes_at_its_rate() {
    let mut hand = Hand::new();
    assert!((hand.width() - 0.1368).abs() < 1e-4, "starts open: {}", hand.width());
    let mut t = 0.0;
    while hand.angle() > hsr::HAND_MOTOR_LOWER + 1e-3 {
        hand.step(Gripper::Close, DT);
        assert!(hand.velocity() >= -hsr::HAND_MOTOR_VELOCITY - REALISED_VEL_SLACK);
        t += DT;
        assert!(t < 5.0, "never closed");
    }
    // 2.038 rad at 1 rad/s, plus the lag's tail.
    assert!((2.0..2.5).contains(&t), "closed in {t} s");
    assert_eq!(hand.width(), 0.0);
    hand.step(Gripper::Hold, DT);
    assert_eq!(hand.target(), hsr::HAND_MOTOR_LOWER, "hold keeps the last target");
    for _ in 0..substeps(3.0) {
        hand.step(Gripper::Open, DT);
    }
    assert!((hand.angle() - hsr::HAND_MOTOR_UPPER).abs() < 1e-4);
}

#[test]
fn gripper_stalls_on_an_object() {
    let mut hand = Hand::new();
    let q_contact = ramm_sim::robot::hand_motor_for_width(0.075); // the authors' cube
    for _ in 0..substeps(3.0) {
        hand.step(Gripper::Close, DT);
        hand.stall_at(q_contact);
    }
    assert!((hand.width() - 0.075).abs() < 1e-4, "{}", hand.width());
    assert_eq!(hand.velocity(), 0.0);
}

// ------------------------------------------------------------------------------------ base

#[test]
fn base_accelerates_at_the_core_limit_then_saturates() {
    let mut base = Base::new();
    let cmd = [1.0, -1.0, 1.0]; // beyond the ±0.5 scale on purpose
    for n in 1..=substeps(1.0) {
        let before = *base.twist();
        base.step(&cmd, DT);
        for i in 0..3 {
            let dv = (base.twist()[i] - before[i]).abs();
            assert!(dv <= HSR.base_accel[i] * DT + TWIST_SLACK, "component {i}: {dv}");
            let ramp = (HSR.base_accel[i] * DT * n as f32).min(HSR.base_scale[i]);
            assert!((base.twist()[i].abs() - ramp).abs() < 1e-5, "component {i} at substep {n}");
        }
    }
    assert_eq!(*base.twist(), [0.5, -0.5, 0.5]);
}

proptest! {
    #[test]
    fn base_never_exceeds_its_accel_or_velocity(
        cmds in proptest::collection::vec(proptest::array::uniform3(-2.0f32..2.0), 1..60),
    ) {
        let mut base = Base::new();
        for c in &cmds {
            let before = *base.twist();
            base.step(c, DT);
            for i in 0..3 {
                let v = base.twist()[i];
                prop_assert!(v.abs() <= HSR.base_scale[i]);
                prop_assert!((v - before[i]).abs() <= HSR.base_accel[i] * DT + TWIST_SLACK);
            }
        }
    }
}

/// Drives `base` at `cmd` until the twist has settled on it.
fn settle(base: &mut Base, cmd: &[f32; 3]) {
    for _ in 0..substeps(1.0) {
        base.step(cmd, DT);
    }
    assert_eq!(base.twist(), cmd);
}

#[test]
fn constant_twist_drives_a_straight_line() {
    let mut base = Base::new();
    base.reset(Planar::new(0.0, 0.0, 0.7));
    let cmd = [0.3, 0.2, 0.0];
    settle(&mut base, &cmd);
    let p0 = *base.planar();
    let n = substeps(3.0);
    for _ in 0..n {
        base.step(&cmd, DT);
    }
    let t = n as f32 * DT;
    let (s, c) = 0.7f32.sin_cos();
    let want = (p0.x + t * (c * 0.3 - s * 0.2), p0.y + t * (s * 0.3 + c * 0.2));
    let p = base.planar();
    assert!(
        (p.x - want.0).abs() < INTEGRATION_TOL_M && (p.y - want.1).abs() < INTEGRATION_TOL_M,
        "{p:?} vs {want:?}"
    );
    assert!((p.yaw - 0.7).abs() < 1e-6);
}

#[test]
fn constant_twist_drives_a_circle() {
    // vx 0.4 m/s, wz 0.4 rad/s: radius 1 m, one lap in 2π/0.4 s.
    let mut base = Base::new();
    let cmd = [0.4, 0.0, 0.4];
    settle(&mut base, &cmd);
    let p0 = *base.planar();
    // The centre is 1 m to the robot's left.
    let centre = (p0.x - p0.yaw.sin(), p0.y + p0.yaw.cos());
    let lap = TAU / 0.4;
    let n = substeps(lap);
    for _ in 0..n {
        base.step(&cmd, DT);
        let p = base.planar();
        let r = ((p.x - centre.0).powi(2) + (p.y - centre.1).powi(2)).sqrt();
        assert!((r - 1.0).abs() < INTEGRATION_TOL_M, "radius {r}");
    }
    // n·DT differs from the lap by < DT/2; compare against the exact arc at n·DT.
    let phase = 0.4 * n as f32 * DT;
    let p = base.planar();
    let yaw = p0.yaw + phase;
    let want = (centre.0 + yaw.sin(), centre.1 - yaw.cos());
    assert!(
        (p.x - want.0).abs() < INTEGRATION_TOL_M && (p.y - want.1).abs() < INTEGRATION_TOL_M,
        "{p:?} vs {want:?}"
    );
}

#[test]
fn odometry_is_relative_to_the_episode_start() {
    let mut base = Base::new();
    base.reset(Planar::new(1.0, 2.0, PI / 2.0));
    assert_eq!(base.odometry_pose(), [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    let cmd = [0.5, 0.0, 0.0];
    for _ in 0..substeps(2.0) {
        base.step(&cmd, DT);
    }
    // World: driving +y (heading π/2); odometry: driving +x.
    let w = base.planar();
    assert!((w.x - 1.0).abs() < 1e-4 && w.y > 2.5, "{w:?}");
    let [x, y, z, qw, qx, qy, qz] = base.odometry_pose();
    assert!(x > 0.5 && y.abs() < 1e-4 && z == 0.0, "{x} {y}");
    assert!((qw - 1.0).abs() < 1e-6 && qx == 0.0 && qy == 0.0 && qz.abs() < 1e-6);
    assert_eq!(base.odometry_twist(), [0.5, 0.0, 0.0, 0.0, 0.0, 0.0]);

    // A turn shows up as the odometry quaternion about z.
    base.reset(Planar::new(0.0, 0.0, 3.0));
    let cmd = [0.0, 0.0, 0.5];
    settle(&mut base, &cmd);
    let yaw = ramm_sim::robot::base::wrap_angle(base.planar().yaw - 3.0);
    let [.., qw, _, _, qz] = base.odometry_pose();
    assert!((2.0 * qz.atan2(qw) - yaw).abs() < 1e-5);
    assert!(base.planar().yaw >= -PI && base.planar().yaw < PI, "wrapped");
}

// ------------------------------------------------------------------------------------ with ramm-core

#[test]
fn sim_twist_reaches_each_core_command_within_its_control_step() {
    // The post-processor ramps the command by base_accel·(1/30) per tick; the sim ramps the twist
    // by base_accel·(1/120) per substep, so after 4 substeps it sits on the command.
    let mut post = Postprocessor::new(HSR);
    let mut robot = Robot::new();
    let q0 = [0.3, -1.0, 0.0, 0.0, 0.0];
    robot.arm.reset(&q0);
    let raws: [[f32; 8]; 4] = [
        [1.0, -1.0, 1.0, 1.0, -1.0, 1.0, 1.0, -1.0],
        [1.0, 1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [-0.3, 0.2, 0.1, -1.0, 1.0, -1.0, 0.0, 1.0],
        [0.0; 8],
    ];
    for raw in raws.iter().cycle().take(120) {
        let sp = post.apply(raw, robot.arm.positions(), SUBSTEPS as f32 * DT);
        for _ in 0..SUBSTEPS {
            robot.substep(&sp);
        }
        for i in 0..3 {
            assert!(
                (robot.base.twist()[i] - sp.base_twist[i]).abs() < 1e-5,
                "{:?} vs {:?}",
                robot.base.twist(),
                sp.base_twist
            );
        }
    }
}

#[test]
fn robot_state_uses_the_core_layout() {
    let mut robot = Robot::new();
    robot.base.reset(Planar::new(5.0, -1.0, 1.0));
    robot.arm.reset(&[0.2, -0.5, 0.1, 0.3, 0.0]);
    let sp = Setpoint {
        base_twist: [0.1, 0.05, 0.2],
        arm_targets: [0.3, -0.5, 0.1, 0.3, 0.0],
        gripper: Gripper::Hold,
    };
    for _ in 0..SUBSTEPS {
        robot.substep(&sp);
    }
    let links = LinkPoses::at(&robot.joints());
    let s = robot.state(&links);
    assert!(s.is_finite());
    assert_eq!(s.joint_pos, *robot.arm.positions());
    assert_eq!(s.joint_vel, *robot.arm.velocities());
    assert!(s.joint_vel[0] > 0.0, "the lift is moving");
    assert_eq!(
        s.base_vel,
        [robot.base.twist()[0], robot.base.twist()[1], 0.0, 0.0, 0.0, robot.base.twist()[2]]
    );
    let ee = links.ee_tcp();
    assert_eq!(&s.ee_pose[..3], &ee.translation.to_array());
    assert!(s.ee_pose[3] >= 0.0, "canonical quaternion sign");
    let norm: f32 = s.ee_pose[3..].iter().map(|x| x * x).sum();
    assert!((norm - 1.0).abs() < 1e-5);
}
