//! The control loop's rules on a manual clock: schedule and overruns, β handling, stale and
//! non-finite inputs → safe command, depth sanitisation, episode resets.

use ramm_core::arch::NAV_STUDENT_CPU;
use ramm_core::control::{
    ControlConfig, ControlLoop, Micros, Mode, PERIOD_30HZ_US, SafeReason, SensorFrame,
};
use ramm_core::obs::{DEPTH_LEN, RobotState, TaskInput};
use ramm_core::policy::Policy;
use ramm_core::weights::Blob;
use ramm_tests::random_blob;

const P: Micros = PERIOD_30HZ_US;

fn robot() -> RobotState {
    RobotState {
        base_pose: [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        joint_pos: [0.3, -1.57, 0.0, 0.0, 0.0],
        ee_pose: [0.16, 0.08, 0.8, 1.0, 0.0, 0.0, 0.0],
        ..RobotState::default()
    }
}

fn frame<'a>(now: Micros, depth: &'a [f32]) -> SensorFrame<'a> {
    SensorFrame {
        proprio_stamp: now,
        robot: robot(),
        task: TaskInput::Navigation { ee_target: [1.0, 0.5, 0.7] },
        depth_stamp: now,
        depth,
        episode_start: false,
    }
}

/// Runs `f` with a fresh loop around a random-weight student.
fn with_loop(f: impl FnOnce(&mut ControlLoop<'_, '_>)) {
    let spec = &NAV_STUDENT_CPU;
    let buf = random_blob(spec, 21);
    let blob = Blob::parse(buf.bytes()).unwrap();
    let (mut mem, mut scr, mut obs) =
        (vec![0.0; spec.memory_len()], vec![0.0; spec.scratch_len()], vec![0.0; spec.obs_len()]);
    let policy = Policy::new(spec, &blob, &mut mem, &mut scr).unwrap();
    let mut ctl = ControlLoop::new(policy, ControlConfig::hsr((-1.0, 1.0), 0.0), &mut obs).unwrap();
    f(&mut ctl);
}

#[test]
fn valid_ticks_run_the_policy() {
    let depth = vec![2.0; DEPTH_LEN];
    with_loop(|ctl| {
        for k in 0..5 {
            let cmd = ctl.tick(k * P, &frame(k * P, &depth), 0.3);
            assert_eq!(cmd.mode, Mode::Policy);
            assert!(!cmd.beta_adjusted);
            assert_eq!(cmd.beta, 0.3);
        }
        assert_eq!(ctl.stats().overruns, 0);
        assert_eq!(ctl.stats().safe_ticks, 0);
    });
}

#[test]
fn late_ticks_count_overruns_and_the_schedule_does_not_drift() {
    let depth = vec![2.0; DEPTH_LEN];
    with_loop(|ctl| {
        ctl.tick(0, &frame(0, &depth), 0.0);
        ctl.tick(P + 100, &frame(P + 100, &depth), 0.0); // a little late: fine
        assert_eq!(ctl.stats().overruns, 0);
        // The next deadline is 2P (not P + 100 + P). Arriving at 4P + 5 misses 2P and 3P.
        ctl.tick(4 * P + 5, &frame(4 * P + 5, &depth), 0.0);
        assert_eq!(ctl.stats().overruns, 2);
        ctl.tick(5 * P, &frame(5 * P, &depth), 0.0);
        assert_eq!(ctl.stats().overruns, 2, "back on schedule");
    });
}

#[test]
fn beta_is_clamped_and_nan_keeps_the_last_valid_beta() {
    let depth = vec![2.0; DEPTH_LEN];
    with_loop(|ctl| {
        let c = ctl.tick(0, &frame(0, &depth), 3.0);
        assert_eq!((c.beta, c.beta_adjusted), (1.0, true));
        let c = ctl.tick(P, &frame(P, &depth), -0.25);
        assert_eq!((c.beta, c.beta_adjusted), (-0.25, false));
        let c = ctl.tick(2 * P, &frame(2 * P, &depth), f32::NAN);
        assert_eq!((c.beta, c.beta_adjusted), (-0.25, true));
        assert_eq!(c.mode, Mode::Policy);
        assert_eq!(ctl.stats().beta_adjusted, 2);
    });
}

#[test]
fn stale_or_future_inputs_give_the_safe_command() {
    let depth = vec![2.0; DEPTH_LEN];
    with_loop(|ctl| {
        let now = 10 * P;
        ctl.tick(now, &frame(now, &depth), 0.0);
        let mut f = frame(now + P, &depth);
        f.proprio_stamp = now + P - 3 * P;
        let c = ctl.tick(now + P, &f, 0.0);
        assert_eq!(c.mode, Mode::Safe(SafeReason::StaleProprio));
        assert!(c.base_stopped() && c.gripper_held());
        assert_eq!(c.setpoint.arm_targets, robot().joint_pos, "arm held where it is measured");

        let mut f = frame(now + 2 * P, &depth);
        f.depth_stamp = now + 2 * P - 200_000;
        assert_eq!(ctl.tick(now + 2 * P, &f, 0.0).mode, Mode::Safe(SafeReason::StaleDepth));

        let mut f = frame(now + 3 * P, &depth);
        f.depth_stamp = now + 4 * P;
        assert_eq!(ctl.tick(now + 3 * P, &f, 0.0).mode, Mode::Safe(SafeReason::StaleDepth));

        let f = frame(now + 4 * P, &depth[..100]);
        assert_eq!(ctl.tick(now + 4 * P, &f, 0.0).mode, Mode::Safe(SafeReason::BadDepthShape));

        let mut f = frame(now + 5 * P, &depth);
        f.task =
            TaskInput::Pick { obj_target: [0.0; 3], obj_position: [0.0; 3], obj_visible: false };
        assert_eq!(ctl.tick(now + 5 * P, &f, 0.0).mode, Mode::Safe(SafeReason::WrongTask));

        let s = ctl.stats();
        assert_eq!((s.stale_proprio, s.stale_depth, s.safe_ticks), (1, 2, 5));
        // Depth captured within 150 ms is fine (held 10 Hz frame).
        let mut f = frame(now + 6 * P, &depth);
        f.depth_stamp = now + 6 * P - 100_000;
        assert_eq!(ctl.tick(now + 6 * P, &f, 0.0).mode, Mode::Policy);
    });
}

#[test]
fn non_finite_proprio_is_safe_and_nan_depth_is_sanitised() {
    let mut depth = vec![2.0; DEPTH_LEN];
    with_loop(|ctl| {
        for (i, bad) in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY].into_iter().enumerate() {
            let mut f = frame(i as Micros * P, &depth);
            f.robot.joint_vel[2] = bad;
            let c = ctl.tick(i as Micros * P, &f, 0.0);
            assert_eq!(c.mode, Mode::Safe(SafeReason::NonFiniteProprio));
            assert!(c.base_stopped());
        }
        let mut f = frame(3 * P, &depth);
        f.task = TaskInput::Navigation { ee_target: [f32::NAN, 0.0, 0.0] };
        assert_eq!(ctl.tick(3 * P, &f, 0.0).mode, Mode::Safe(SafeReason::NonFiniteProprio));
        assert_eq!(ctl.stats().nonfinite_proprio, 4);
    });
    depth[0] = f32::NAN;
    depth[1] = f32::INFINITY;
    depth[2] = -3.0;
    depth[3] = 0.05;
    with_loop(|ctl| {
        let c = ctl.tick(0, &frame(0, &depth), 0.0);
        assert_eq!(c.mode, Mode::Policy);
        assert!(c.raw_action.iter().all(|a| a.is_finite()));
        assert_eq!(ctl.stats().depth_pixels_sanitised, 4);
    });
}

#[test]
fn nan_depth_reads_as_max_range() {
    // A NaN pixel must behave exactly like a 10 m reading.
    let mut nan = vec![2.0; DEPTH_LEN];
    nan[500] = f32::NAN;
    let mut far = vec![2.0; DEPTH_LEN];
    far[500] = 10.0;
    let mut a = None;
    with_loop(|ctl| a = Some(ctl.tick(0, &frame(0, &nan), 0.0).raw_action));
    let mut b = None;
    with_loop(|ctl| b = Some(ctl.tick(0, &frame(0, &far), 0.0).raw_action));
    assert_eq!(a, b);
}

#[test]
fn episode_start_resets_the_recurrent_state() {
    let depth = vec![2.0; DEPTH_LEN];
    with_loop(|ctl| {
        let mut f = frame(0, &depth);
        f.episode_start = true;
        let first = ctl.tick(0, &f, 0.0);
        for k in 1..4 {
            ctl.tick(k * P, &frame(k * P, &depth), 0.0);
        }
        let hn = ctl.policy().spec().hidden;
        let (mut h, mut c) = (vec![0.0; hn], vec![0.0; hn]);
        ctl.policy().state(&mut h, &mut c).unwrap();
        assert!(h.iter().any(|&h| h != 0.0));
        let mut f = frame(4 * P, &depth);
        f.episode_start = true;
        let again = ctl.tick(4 * P, &f, 0.0);
        assert_eq!(again.raw_action, first.raw_action, "same input after a reset, same action");
        assert_eq!(ctl.stats().resets, 2);
    });
}

/// Regression: a safe command before any policy command used to hold the arm at all-zero
/// targets (flex 0 = arm straight up), so the next policy commands ramped from there.
#[test]
fn safe_command_before_any_policy_command_holds_the_measured_arm() {
    let depth = vec![2.0; DEPTH_LEN];
    with_loop(|ctl| {
        let mut f = frame(10 * P, &depth);
        f.depth_stamp = 0; // stale from the start: no policy command yet
        let c = ctl.tick(10 * P, &f, 0.0);
        assert_eq!(c.mode, Mode::Safe(SafeReason::StaleDepth));
        assert_eq!(c.setpoint.arm_targets, robot().joint_pos);
        // A NaN joint then: hold at the last finite measurement.
        let mut g = frame(11 * P, &depth);
        g.robot.joint_pos[1] = f32::NAN;
        let c = ctl.tick(11 * P, &g, 0.0);
        assert_eq!(c.mode, Mode::Safe(SafeReason::NonFiniteProprio));
        assert_eq!(c.setpoint.arm_targets, robot().joint_pos);
        // The first policy command ramps from the held pose, not from zeros.
        let c = ctl.tick(12 * P, &frame(12 * P, &depth), 0.0);
        assert_eq!(c.mode, Mode::Policy);
        for (t, q) in c.setpoint.arm_targets.iter().zip(robot().joint_pos) {
            assert!((t - q).abs() <= 0.1 + 1e-6, "target {t} vs measured {q}");
        }
    });
}
