//! The control loop's rules on a manual clock: schedule and overruns, β handling, stale and
//! non-finite inputs → safe command, depth sanitisation, episode resets, and the plausibility
//! rules: a clock going back, odometry and joint jumps, joints outside their limits, a blind or
//! frozen camera, and implausible raw actions from corrupt but loadable weights.

use ramm_core::arch::NAV_STUDENT_CPU;
use ramm_core::control::{ControlConfig, ControlLoop, Mode, SafeReason, SensorFrame};
use ramm_core::obs::{DEPTH_LEN, RobotState, TaskInput};
use ramm_core::policy::Policy;
use ramm_core::time::{Instant, PERIOD_30HZ_US};
use ramm_core::weights::Blob;
use ramm_testkit::{AlignedBuf, blob_for, random_blob};

const P: u64 = PERIOD_30HZ_US;

/// The instant `us` microseconds after the clock's origin.
fn at(us: u64) -> Instant {
    Instant::from_micros(us)
}

fn robot() -> RobotState {
    RobotState {
        base_pose: [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        joint_pos: [0.3, -1.57, 0.0, 0.0, 0.0],
        ee_pose: [0.16, 0.08, 0.8, 1.0, 0.0, 0.0, 0.0],
        ..RobotState::default()
    }
}

fn frame<'a>(now: u64, depth: &'a [f32]) -> SensorFrame<'a> {
    SensorFrame {
        proprio_stamp: at(now),
        robot: robot(),
        task: TaskInput::Navigation { ee_target: [1.0, 0.5, 0.7] },
        depth_stamp: at(now),
        depth,
        episode_start: false,
    }
}

/// Runs `f` with a fresh loop around a random-weight student.
fn with_loop(f: impl FnOnce(&mut ControlLoop<'_, '_>)) {
    with_blob(random_blob(&NAV_STUDENT_CPU, 21), f);
}

/// A 2 m wall image with one pixel that tells frame `k` apart (a real sensor's noise does).
fn image(k: u64) -> Vec<f32> {
    let mut d = vec![2.0; DEPTH_LEN];
    d[0] = 2.0 + k as f32 * 1e-3;
    d
}

/// Runs `f` with a fresh loop around the student in `buf`.
fn with_blob(buf: AlignedBuf, f: impl FnOnce(&mut ControlLoop<'_, '_>)) {
    let spec = &NAV_STUDENT_CPU;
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
            let cmd = ctl.tick(at(k * P), &frame(k * P, &depth), 0.3);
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
        ctl.tick(at(0), &frame(0, &depth), 0.0);
        ctl.tick(at(P + 100), &frame(P + 100, &depth), 0.0); // a little late: fine
        assert_eq!(ctl.stats().overruns, 0);
        // The next deadline is 2P (not P + 100 + P). Arriving at 4P + 5 misses 2P and 3P.
        ctl.tick(at(4 * P + 5), &frame(4 * P + 5, &depth), 0.0);
        assert_eq!(ctl.stats().overruns, 2);
        ctl.tick(at(5 * P), &frame(5 * P, &depth), 0.0);
        assert_eq!(ctl.stats().overruns, 2, "back on schedule");
    });
}

#[test]
fn beta_is_clamped_and_nan_keeps_the_last_valid_beta() {
    let depth = vec![2.0; DEPTH_LEN];
    with_loop(|ctl| {
        let c = ctl.tick(at(0), &frame(0, &depth), 3.0);
        assert_eq!((c.beta, c.beta_adjusted), (1.0, true));
        // An episode start takes the requested β at once, whatever the rate rule.
        let mut f = frame(P, &depth);
        f.episode_start = true;
        let c = ctl.tick(at(P), &f, -0.25);
        assert_eq!((c.beta, c.beta_adjusted), (-0.25, false));
        let c = ctl.tick(at(2 * P), &frame(2 * P, &depth), f32::NAN);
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
        ctl.tick(at(now), &frame(now, &depth), 0.0);
        let mut f = frame(now + P, &depth);
        f.proprio_stamp = at(now + P - 3 * P);
        let c = ctl.tick(at(now + P), &f, 0.0);
        assert_eq!(c.mode, Mode::Safe(SafeReason::StaleProprio));
        assert!(c.base_stopped() && c.gripper_held());
        assert_eq!(c.setpoint.arm_targets, robot().joint_pos, "arm held where it is measured");

        let mut f = frame(now + 2 * P, &depth);
        f.depth_stamp = at(now + 2 * P - 200_000);
        assert_eq!(ctl.tick(at(now + 2 * P), &f, 0.0).mode, Mode::Safe(SafeReason::StaleDepth));

        let mut f = frame(now + 3 * P, &depth);
        f.depth_stamp = at(now + 4 * P);
        assert_eq!(ctl.tick(at(now + 3 * P), &f, 0.0).mode, Mode::Safe(SafeReason::StaleDepth));

        let f = frame(now + 4 * P, &depth[..100]);
        assert_eq!(ctl.tick(at(now + 4 * P), &f, 0.0).mode, Mode::Safe(SafeReason::BadDepthShape));

        let mut f = frame(now + 5 * P, &depth);
        f.task =
            TaskInput::Pick { obj_target: [0.0; 3], obj_position: [0.0; 3], obj_visible: false };
        assert_eq!(ctl.tick(at(now + 5 * P), &f, 0.0).mode, Mode::Safe(SafeReason::WrongTask));

        let s = ctl.stats();
        assert_eq!((s.stale_proprio, s.stale_depth, s.safe_ticks), (1, 2, 5));
        // Depth captured within 150 ms is fine (held 10 Hz frame).
        let next = image(1);
        let mut f = frame(now + 6 * P, &next);
        f.depth_stamp = at(now + 6 * P - 100_000);
        assert_eq!(ctl.tick(at(now + 6 * P), &f, 0.0).mode, Mode::Policy);
    });
}

#[test]
fn non_finite_proprio_is_safe_and_nan_depth_is_sanitised() {
    let mut depth = vec![2.0; DEPTH_LEN];
    with_loop(|ctl| {
        for (i, bad) in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY].into_iter().enumerate() {
            let mut f = frame(i as u64 * P, &depth);
            f.robot.joint_vel[2] = bad;
            let c = ctl.tick(at(i as u64 * P), &f, 0.0);
            assert_eq!(c.mode, Mode::Safe(SafeReason::NonFiniteProprio));
            assert!(c.base_stopped());
        }
        let mut f = frame(3 * P, &depth);
        f.task = TaskInput::Navigation { ee_target: [f32::NAN, 0.0, 0.0] };
        assert_eq!(ctl.tick(at(3 * P), &f, 0.0).mode, Mode::Safe(SafeReason::NonFiniteProprio));
        assert_eq!(ctl.stats().nonfinite_proprio, 4);
    });
    depth[0] = f32::NAN;
    depth[1] = f32::INFINITY;
    depth[2] = -3.0;
    depth[3] = 0.05;
    with_loop(|ctl| {
        let c = ctl.tick(at(0), &frame(0, &depth), 0.0);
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
    with_loop(|ctl| a = Some(ctl.tick(at(0), &frame(0, &nan), 0.0).raw_action));
    let mut b = None;
    with_loop(|ctl| b = Some(ctl.tick(at(0), &frame(0, &far), 0.0).raw_action));
    assert_eq!(a, b);
}

#[test]
fn episode_start_resets_the_recurrent_state() {
    let depth = vec![2.0; DEPTH_LEN];
    with_loop(|ctl| {
        let mut f = frame(0, &depth);
        f.episode_start = true;
        let first = ctl.tick(at(0), &f, 0.0);
        for k in 1..4 {
            ctl.tick(at(k * P), &frame(k * P, &depth), 0.0);
        }
        let hn = ctl.policy().spec().hidden;
        let (mut h, mut c) = (vec![0.0; hn], vec![0.0; hn]);
        ctl.policy().state(&mut h, &mut c).unwrap();
        assert!(h.iter().any(|&h| h != 0.0));
        let mut f = frame(4 * P, &depth);
        f.episode_start = true;
        let again = ctl.tick(at(4 * P), &f, 0.0);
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
        f.depth_stamp = at(0); // stale from the start: no policy command yet
        let c = ctl.tick(at(10 * P), &f, 0.0);
        assert_eq!(c.mode, Mode::Safe(SafeReason::StaleDepth));
        assert_eq!(c.setpoint.arm_targets, robot().joint_pos);
        // A NaN joint then: hold at the last finite measurement.
        let mut g = frame(11 * P, &depth);
        g.robot.joint_pos[1] = f32::NAN;
        let c = ctl.tick(at(11 * P), &g, 0.0);
        assert_eq!(c.mode, Mode::Safe(SafeReason::NonFiniteProprio));
        assert_eq!(c.setpoint.arm_targets, robot().joint_pos);
        // The first policy command ramps from the held pose, not from zeros.
        let c = ctl.tick(at(12 * P), &frame(12 * P, &depth), 0.0);
        assert_eq!(c.mode, Mode::Policy);
        for (t, q) in c.setpoint.arm_targets.iter().zip(robot().joint_pos) {
            assert!((t - q).abs() <= 0.1 + 1e-6, "target {t} vs measured {q}");
        }
    });
}

#[test]
fn a_clock_going_back_stops_and_the_schedule_re_anchors() {
    with_loop(|ctl| {
        let t = 400 * P;
        assert_eq!(ctl.tick(at(t), &frame(t, &image((t) / P)), 0.0).mode, Mode::Policy);
        // Back by 10 s, with stamps that follow the clock.
        let back = t - 300 * P;
        let c = ctl.tick(at(back), &frame(back, &image((back) / P)), 0.0);
        assert_eq!(c.mode, Mode::Safe(SafeReason::ClockBackwards));
        assert!(c.base_stopped());
        assert_eq!(ctl.stats().clock_backwards, 1);
        assert_eq!(
            ctl.tick(at(back + P), &frame(back + P, &image((back + P) / P)), 0.0).mode,
            Mode::Policy
        );
        assert_eq!(ctl.stats().overruns, 0, "re-anchored: no phantom overruns");
    });
}

#[test]
fn an_odometry_jump_stops_one_tick_and_real_motion_does_not() {
    with_loop(|ctl| {
        // Driving at 0.7 m/s diagonally (the HSR's commands reach 0.71 m/s): plausible.
        for k in 0..4 {
            let img = image((k * P) / P);
            let mut f = frame(k * P, &img);
            f.robot.base_pose[0] = 0.5 * (k * P) as f32 * 1e-6;
            f.robot.base_pose[1] = 0.5 * (k * P) as f32 * 1e-6;
            assert_eq!(ctl.tick(at(k * P), &f, 0.0).mode, Mode::Policy, "tick {k}");
        }
        let img = image((4 * P) / P);
        let mut f = frame(4 * P, &img);
        f.robot.base_pose[0] = 5.0;
        let c = ctl.tick(at(4 * P), &f, 0.0);
        assert_eq!(c.mode, Mode::Safe(SafeReason::OdometryJump));
        assert!(c.base_stopped());
        assert_eq!(ctl.stats().odometry_jumps, 1);
        // The jumped pose is the new reference: staying there is plausible again.
        let img = image((5 * P) / P);
        let mut f = frame(5 * P, &img);
        f.robot.base_pose[0] = 5.0;
        assert_eq!(ctl.tick(at(5 * P), &f, 0.0).mode, Mode::Policy);
        // A repeated sample (same stamp) is not a motion.
        let img = image((6 * P) / P);
        let mut f = frame(6 * P, &img);
        f.proprio_stamp = at(5 * P);
        f.robot.base_pose[0] = 5.0;
        assert_eq!(ctl.tick(at(6 * P), &f, 0.0).mode, Mode::Policy);
    });
}

#[test]
fn joints_that_jump_or_read_outside_their_limits_stop_and_the_hold_is_the_last_plausible() {
    // The lift at rest on its lower limit (0 m), measured as `lift`, the flex joint as `flex`.
    let arm = |k: u64, lift: f32, flex: f32| {
        let mut f = frame(k * P, &[]);
        f.robot.joint_pos[0] = lift;
        f.robot.joint_pos[1] = flex;
        f
    };
    with_loop(|ctl| {
        let mut tick = |k: u64, lift: f32, flex: f32| {
            let img = image(k);
            let f = SensorFrame { depth: &img, ..arm(k, lift, flex) };
            ctl.tick(at(k * P), &f, 0.0)
        };
        assert_eq!(tick(0, 0.0, -1.57).mode, Mode::Policy);
        // Noise at a limit (2 cm below it) is fine.
        assert_eq!(tick(1, -0.02, -1.57).mode, Mode::Policy);
        // 4 cm below it (inside a CAN encoding margin, outside the 3 cm one): a stop, holding
        // the last plausible reading.
        let c = tick(2, -0.04, -1.57);
        assert_eq!(c.mode, Mode::Safe(SafeReason::JointImplausible));
        assert_eq!(&c.setpoint.arm_targets[..2], &[-0.02, -1.57]);
        // The flex joint moving 1 rad in one tick (its limit: 1.2 rad/s, 0.04 rad per tick).
        let c = tick(3, 0.0, -0.57);
        assert_eq!(c.mode, Mode::Safe(SafeReason::JointImplausible));
        assert_eq!(&c.setpoint.arm_targets[..2], &[-0.02, -1.57], "not at the jumped reading");
        // At its limit speed it is fine again (from the jumped reading, now the reference).
        assert_eq!(tick(4, 0.0, -0.57 + 0.04).mode, Mode::Policy);
    });
}

#[test]
fn a_blind_camera_stops_and_a_partly_empty_view_does_not() {
    let mut near = vec![0.05; DEPTH_LEN];
    near[..100].fill(2.0); // 98 % nearer than 0.2 m: covered lens
    for (what, frame_of_blind) in [
        ("all NaN", vec![f32::NAN; DEPTH_LEN]),
        ("all zero", vec![0.0; DEPTH_LEN]),
        ("all +inf", vec![f32::INFINITY; DEPTH_LEN]),
        ("covered", near),
    ] {
        with_loop(|ctl| {
            for k in 0..3 {
                let c = ctl.tick(at(k * P), &frame(k * P, &frame_of_blind), 0.0);
                assert_eq!(c.mode, Mode::Safe(SafeReason::DepthBlind), "{what}");
                assert!(c.base_stopped(), "{what}");
            }
            assert_eq!(ctl.stats().depth_blind, 3, "{what}");
        });
    }
    // 90 % without a return (open space beyond the range): the policy runs.
    let mut far = vec![f32::NAN; DEPTH_LEN];
    far[..DEPTH_LEN / 10 + 1].fill(1.5);
    with_loop(|ctl| assert_eq!(ctl.tick(at(0), &frame(0, &far), 0.0).mode, Mode::Policy));
}

/// The blind-camera rule on real camera frames: 640×480 Xtion images reprojected into the
/// policy's camera (`ramm_core::camera`). No return anywhere, the OpenNI zero and a wall nearer
/// than the sensor's 0.5 m minimum range all become a blind camera; a wall at 2 m runs the policy
/// in the Xtion's own policy camera.
#[test]
fn xtion_frames_that_see_nothing_stop_as_a_blind_camera() {
    use ramm_core::camera::{Camera, DepthImage, reproject};
    let xtion = Camera::XTION;
    let n = xtion.len();
    let reprojected = |img: DepthImage<'_>, to: &Camera| {
        let mut out = vec![0.0; DEPTH_LEN];
        reproject(img, &xtion, 640, Camera::XTION_RANGE, to, &mut out).unwrap();
        out
    };
    let (nan, zero, near) = (vec![f32::NAN; n], vec![0u16; n], vec![0.3f32; n]);
    for to in [Camera::HSR_HEAD, xtion.at_policy_size()] {
        for (what, img) in [
            ("all NaN", DepthImage::Metres(&nan)),
            ("all zero", DepthImage::Millimetres(&zero)),
            ("a wall at 0.3 m", DepthImage::Metres(&near)),
        ] {
            let depth = reprojected(img, &to);
            with_loop(|ctl| {
                let c = ctl.tick(at(0), &frame(0, &depth), 0.0);
                assert_eq!(c.mode, Mode::Safe(SafeReason::DepthBlind), "{what}, {to:?}");
                assert!(c.base_stopped());
            });
        }
    }
    let wall = vec![2.0f32; n];
    let depth = reprojected(DepthImage::Metres(&wall), &xtion.at_policy_size());
    with_loop(|ctl| assert_eq!(ctl.tick(at(0), &frame(0, &depth), 0.0).mode, Mode::Policy));
}

#[test]
fn a_frozen_camera_stops_once_its_image_is_older_than_the_depth_limit() {
    with_loop(|ctl| {
        let frozen = image(0);
        // Re-stamped every tick, unchanged: fine for 150 ms from its first capture.
        for k in 0..=4 {
            assert_eq!(ctl.tick(at(k * P), &frame(k * P, &frozen), 0.0).mode, Mode::Policy, "{k}");
        }
        for k in 5..300 {
            let c = ctl.tick(at(k * P), &frame(k * P, &frozen), 0.0);
            assert_eq!(c.mode, Mode::Safe(SafeReason::DepthFrozen), "tick {k}");
        }
        assert_eq!(ctl.stats().depth_frozen, 295);
        // A new image: the policy resumes.
        let live = image(1);
        assert_eq!(ctl.tick(at(300 * P), &frame(300 * P, &live), 0.0).mode, Mode::Policy);
    });
    // A live camera: a new image every third tick, held in between, runs for ever.
    with_loop(|ctl| {
        for k in 0..300 {
            let cam = image(k / 3);
            let mut f = frame(k * P, &cam);
            f.depth_stamp = at((k - k % 3) * P);
            assert_eq!(ctl.tick(at(k * P), &f, 0.0).mode, Mode::Policy, "tick {k}");
        }
    });
}

#[test]
fn corrupt_but_loadable_weights_give_action_faults_not_motion() {
    let spec = &NAV_STUDENT_CPU;
    let good = random_blob(spec, 21);
    let good = Blob::parse(good.bytes()).unwrap();
    // One output bias at 3e38: the blob parses and the policy runs.
    let bad = blob_for(spec, |_, name, n| {
        let mut v = good.tensor(name).unwrap().as_f32().unwrap().to_vec();
        assert_eq!(v.len(), n);
        if name == "mlp.2.bias" {
            v[0] = 3e38;
        }
        v
    });
    let depth = vec![2.0; DEPTH_LEN];
    with_blob(bad, |ctl| {
        for k in 0..3 {
            let c = ctl.tick(at(k * P), &frame(k * P, &depth), 0.0);
            assert_eq!(c.mode, Mode::Safe(SafeReason::ActionFault));
            assert!(c.base_stopped() && c.raw_action.iter().all(|&a| a == 0.0));
        }
        assert_eq!(ctl.stats().action_faults, 3);
    });
}

/// The β rules within an episode: the deployed one moves β by at most 1 per second towards the
/// request (flagged while it lags), the free one follows at once, the episode-start one waits for
/// the next episode; every rule takes the request at an episode start.
#[test]
fn beta_changes_within_an_episode_follow_the_rule() {
    use ramm_core::control::BetaRule;
    let run = |rule: BetaRule, requests: &[(f32, bool)]| {
        let spec = &NAV_STUDENT_CPU;
        let buf = random_blob(spec, 21);
        let blob = Blob::parse(buf.bytes()).unwrap();
        let (mut mem, mut scr, mut obs) = (
            vec![0.0; spec.memory_len()],
            vec![0.0; spec.scratch_len()],
            vec![0.0; spec.obs_len()],
        );
        let policy = Policy::new(spec, &blob, &mut mem, &mut scr).unwrap();
        let cfg = ControlConfig { beta_rule: rule, ..ControlConfig::hsr((-1.0, 1.0), 0.0) };
        let mut ctl = ControlLoop::new(policy, cfg, &mut obs).unwrap();
        let mut seen = Vec::new();
        for (k, &(beta, start)) in requests.iter().enumerate() {
            let k = k as u64;
            let img = image(k);
            let mut f = frame(k * P, &img);
            f.episode_start = start;
            let c = ctl.tick(at(k * P), &f, beta);
            assert_eq!(c.mode, Mode::Policy);
            seen.push((c.beta, c.beta_adjusted));
        }
        seen
    };
    // −1 at the start, then +1 requested for 3 ticks, then a new episode at +1.
    let requests = [(-1.0, true), (1.0, false), (1.0, false), (1.0, false), (1.0, true)];
    let step = PERIOD_30HZ_US as f32 * 1e-6; // 1 per second × one period
    let rated = run(BetaRule::HSR, &requests);
    assert_eq!(BetaRule::HSR, BetaRule::RateLimited(1.0));
    for (k, &(b, adjusted)) in rated.iter().enumerate().take(4).skip(1) {
        let want = -1.0 + k as f32 * step;
        assert!((b - want).abs() < 1e-6 && adjusted, "tick {k}: {b} vs {want}");
    }
    assert_eq!(rated[4], (1.0, false), "an episode start takes the request");
    let free = run(BetaRule::Free, &requests);
    assert!(free.iter().skip(1).all(|&(b, adj)| b == 1.0 && !adj), "{free:?}");
    let start_only = run(BetaRule::EpisodeStart, &requests);
    assert!(start_only[1..4].iter().all(|&(b, adj)| b == -1.0 && adj), "{start_only:?}");
    assert_eq!(start_only[4], (1.0, false));
}
