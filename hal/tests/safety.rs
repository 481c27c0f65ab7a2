//! The safety layer on its own: each rule, and properties over arbitrary command streams.

use proptest::prelude::*;
use ramm_core::action::{Gripper, Setpoint};
use ramm_hal::error::ErrorKind;
use ramm_hal::limits::HSR;
use ramm_hal::safety::{Safety, SafetyConfig, StopReason};
use ramm_hal::types::{ArmPose, JointState, Stamped};
use ramm_hal::units::{Duration, Instant, PERIOD};

const Q0: [f32; 5] = [0.3, -1.57, 0.0, 0.0, 0.0];

fn state(at: Instant, q: [f32; 5]) -> Stamped<JointState> {
    Stamped::new(at, JointState { position: ArmPose::from_array(q), ..Default::default() })
}

fn sp(twist: [f32; 3], arm: [f32; 5]) -> Setpoint {
    Setpoint { base_twist: twist, arm_targets: arm, gripper: Gripper::Hold }
}

fn t(k: u64) -> Instant {
    Instant::ZERO + PERIOD.saturating_mul(k)
}

#[test]
fn a_valid_command_passes_unchanged() {
    let mut s = Safety::new(SafetyConfig::HSR);
    let v = s.gate(t(0), Some(&sp([0.05, 0.0, -0.05], Q0)), Some(&state(t(0), Q0)));
    assert_eq!(v.stop, None);
    assert!(!v.limited);
    assert_eq!(v.twist.to_array(), [0.05, 0.0, -0.05]);
    assert_eq!(v.arm.unwrap().to_array(), Q0);
}

#[test]
fn speed_acceleration_position_lead_and_rate_limits() {
    let mut s = Safety::new(SafetyConfig::HSR);
    let m = state(t(0), Q0);
    // From rest, 2 m/s asked: clamped to 0.5, then to 1.6 m/s² · 33 ms.
    let v = s.gate(t(0), Some(&sp([2.0, 0.0, 0.0], Q0)), Some(&m));
    assert!(v.limited);
    assert!((v.twist.vx.get() - 1.6 * PERIOD.as_secs_f32() * 1.05).abs() < 1e-4, "{v:?}");
    // Slowing down is never limited.
    let v = s.gate(t(1), Some(&sp([0.0, 0.0, 0.0], Q0)), Some(&state(t(1), Q0)));
    assert_eq!(v.twist.vx.get(), 0.0);
    // Beyond the joint limit, far from the measured position, faster than the servo.
    let far = [0.9, -1.57, 0.0, 0.0, 0.0];
    let v = s.gate(t(2), Some(&sp([0.0; 3], far)), Some(&state(t(2), Q0)));
    let lift = v.arm.unwrap().lift.get();
    assert!((lift - (0.3 + 0.2 * PERIOD.as_secs_f32() * 1.05)).abs() < 1e-4, "{lift}");
    let st = s.stats();
    assert!(st.speed_clamps >= 1 && st.accel_clamps >= 1);
    assert!(st.position_clamps >= 1 && st.lead_clamps >= 1 && st.rate_clamps >= 1);
}

#[test]
fn command_timeout_holds_then_stops() {
    let mut s = Safety::new(SafetyConfig::HSR);
    s.gate(t(0), Some(&sp([0.05, 0.0, 0.0], Q0)), Some(&state(t(0), Q0)));
    // Missing commands within 100 ms repeat the last output...
    for k in 1..=3 {
        let v = s.gate(t(k), None, Some(&state(t(k), Q0)));
        assert_eq!((v.stop, v.twist.vx.get()), (None, 0.05), "tick {k}");
    }
    // ...the 4th (133 ms) is a safe stop.
    let v = s.gate(t(4), None, Some(&state(t(4), Q0)));
    assert_eq!(v.stop, Some(StopReason::CommandTimeout));
    assert!(v.base_stopped());
    assert_eq!(v.arm.unwrap().to_array(), Q0, "arm held where it is");
    // A new command resumes, ramping from rest.
    let v = s.gate(t(5), Some(&sp([0.5, 0.0, 0.0], Q0)), Some(&state(t(5), Q0)));
    assert_eq!(v.stop, None);
    assert!(v.twist.vx.get() < 0.06);
}

#[test]
fn stale_missing_and_future_states_stop() {
    let mut s = Safety::new(SafetyConfig::HSR);
    let c = sp([0.05, 0.0, 0.0], Q0);
    assert_eq!(s.gate(t(0), Some(&c), None).stop, Some(StopReason::NoState));
    assert_eq!(s.gate(t(4), Some(&c), Some(&state(t(0), Q0))).stop, Some(StopReason::StaleState));
    assert_eq!(s.gate(t(4), Some(&c), Some(&state(t(5), Q0))).stop, Some(StopReason::StaleState));
    assert_eq!(s.gate(t(4), Some(&c), Some(&state(t(1), Q0))).stop, None, "99.999 ms is fresh");
}

#[test]
fn invalid_commands_stop_for_that_tick_only() {
    let mut s = Safety::new(SafetyConfig::HSR);
    let m = state(t(0), Q0);
    let v = s.gate(t(0), Some(&sp([f32::NAN, 0.0, 0.0], Q0)), Some(&m));
    assert_eq!(v.stop, Some(StopReason::InvalidCommand));
    let mut q = Q0;
    q[2] = f32::INFINITY;
    assert_eq!(
        s.gate(t(1), Some(&sp([0.0; 3], q)), Some(&m)).stop,
        Some(StopReason::InvalidCommand)
    );
    assert_eq!(s.gate(t(1), Some(&sp([0.0; 3], Q0)), Some(&state(t(1), Q0))).stop, None);
    assert_eq!(s.stats().invalid_commands, 2);
}

#[test]
fn estop_and_faults_latch_until_reset() {
    let mut s = Safety::new(SafetyConfig::HSR);
    let c = sp([0.05, 0.0, 0.0], Q0);
    s.report(ErrorKind::Timeout);
    s.report(ErrorKind::Protocol);
    assert_eq!(s.gate(t(0), Some(&c), Some(&state(t(0), Q0))).stop, None, "counted only");
    s.report(ErrorKind::BusOff);
    for k in 1..10 {
        let v = s.gate(t(k), Some(&c), Some(&state(t(k), Q0)));
        assert_eq!(v.stop, Some(StopReason::Fault(ErrorKind::BusOff)));
    }
    s.engage_estop();
    assert!(s.reset(true), "the e-stop input is still engaged: nothing clears");
    assert!(!s.reset(false));
    assert_eq!(s.gate(t(10), Some(&c), Some(&state(t(10), Q0))).stop, None);
    assert_eq!((s.stats().faults, s.stats().estops, s.stats().reports), (1, 1, 3));
}

#[test]
fn a_non_finite_joint_reading_stops_and_never_becomes_a_target() {
    let mut s = Safety::new(SafetyConfig::HSR);
    let c = sp([0.1, 0.0, 0.0], Q0);
    let v = s.gate(t(0), Some(&c), Some(&state(t(0), Q0)));
    let sent = v.arm.unwrap().to_array();
    for (k, bad) in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY].into_iter().enumerate() {
        let mut q = Q0;
        q[k] = bad;
        let k = k as u64 + 1;
        let v = s.gate(
            t(k),
            Some(&sp([0.1, 0.0, 0.0], [0.69, -1.57, 0.0, 0.0, 0.0])),
            Some(&state(t(k), q)),
        );
        assert_eq!(v.stop, Some(StopReason::InvalidState));
        assert!(v.base_stopped());
        assert_eq!(v.arm.unwrap().to_array(), sent, "held at the last targets, not the reading");
    }
    // The controller's own hold with a NaN reading holds there too.
    let mut q = Q0;
    q[0] = f32::NAN;
    let v = s.hold(t(4), Some(&state(t(4), q)));
    assert!(v.arm.unwrap().to_array().iter().all(|x| x.is_finite()), "{v:?}");
    assert_eq!(s.stats().invalid_states, 3);
    // A finite reading resumes, from rest.
    let v = s.gate(t(5), Some(&c), Some(&state(t(5), Q0)));
    assert_eq!(v.stop, None);
    assert!(v.twist.vx.get() < 0.06);
}

#[test]
fn the_hold_position_is_frozen_while_stopped() {
    let mut s = Safety::new(SafetyConfig::HSR);
    s.gate(t(0), Some(&sp([0.0; 3], Q0)), Some(&state(t(0), Q0)));
    s.engage_estop();
    let v = s.gate(t(1), None, Some(&state(t(1), Q0)));
    let drifted = [0.35, -1.5, 0.1, 0.0, 0.0];
    let w = s.gate(t(2), None, Some(&state(t(2), drifted)));
    assert_eq!(v.arm, w.arm, "the arm is held where the stop began, not chased");
}

fn finite_or_not() -> impl Strategy<Value = f32> {
    prop_oneof![8 => -5.0f32..5.0, 1 => Just(f32::NAN), 1 => Just(f32::INFINITY)]
}

proptest! {
    /// Whatever the controller asks, every output is within the envelope: speeds, joint
    /// limits, target rates (a stop may go straight to the measured position); and after a
    /// latching fault every output stands still.
    #[test]
    fn outputs_stay_in_the_envelope(
        cmds in proptest::collection::vec((proptest::array::uniform3(finite_or_not()), proptest::array::uniform5(finite_or_not()), any::<bool>()), 1..60),
        fault_at in 0usize..80,
        gaps in proptest::collection::vec(0u64..3, 60),
    ) {
        let mut s = Safety::new(SafetyConfig::HSR);
        let mut now = Instant::from_micros(1_000_000);
        let mut prev: Option<(Instant, [f32; 3], [f32; 5])> = None;
        let lo = HSR.joint_lower.to_array();
        let hi = HSR.joint_upper.to_array();
        let vel = HSR.joint_velocity.to_array();
        let speed = HSR.base_speed.to_array();
        for (i, (twist, arm, present)) in cmds.iter().enumerate() {
            if i == fault_at {
                s.report(ErrorKind::Fault);
            }
            let c = sp(*twist, *arm);
            let v = s.gate(now, present.then_some(&c), Some(&state(now, Q0)));
            let tw = v.twist.to_array();
            for k in 0..3 {
                prop_assert!(tw[k].is_finite() && tw[k].abs() <= speed[k] + 1e-6);
            }
            if let Some(a) = v.arm {
                let a = a.to_array();
                for j in 0..5 {
                    prop_assert!(a[j] >= lo[j] - 1e-6 && a[j] <= hi[j] + 1e-6, "{a:?}");
                    if v.stop.is_some() {
                        // A stop holds where the arm is (measured) or where it was sent.
                        let held = a[j] == Q0[j] || prev.is_some_and(|(_, _, pa)| pa[j] == a[j]);
                        prop_assert!(held, "joint {j} held at {}", a[j]);
                    } else if let Some((pt, _, pa)) = prev {
                        let dt = now.saturating_since(pt).min(PERIOD.saturating_mul(2)).as_secs_f32();
                        prop_assert!((a[j] - pa[j]).abs() <= vel[j] * dt * 1.05 + 1e-5, "joint {j}");
                    }
                }
                prev = Some((now, tw, a));
            }
            if i >= fault_at {
                prop_assert!(v.base_stopped(), "moving after a fault");
                prop_assert_eq!(v.stop, Some(StopReason::Fault(ErrorKind::Fault)));
            }
            now += PERIOD + Duration::from_micros(gaps[i] * 10_000);
        }
    }
}

/// How old the measured state is at a tick.
#[derive(Clone, Copy, Debug)]
enum Age {
    Fresh(u64),
    Stale(u64),
    Future(u64),
    Missing,
}

fn age() -> impl Strategy<Value = Age> {
    prop_oneof![
        16 => (0u64..=100_000).prop_map(Age::Fresh),
        2 => (100_001u64..400_000).prop_map(Age::Stale),
        1 => (1u64..50_000).prop_map(Age::Future),
        1 => Just(Age::Missing),
    ]
}

/// One tick: the command (its twist new or the previous tick's, arm targets, present or not),
/// the measured joints (a fraction of the way from 0.05 below the lower limit to 0.05 above the
/// upper, or the previous tick's; sometimes one of them non-finite), their age, and the extra
/// time before the tick.
type Tick = (([f32; 3], bool, [f32; 5], bool), ([f32; 5], bool, bool), Age, u64);

fn tick() -> impl Strategy<Value = Tick> {
    (
        (
            proptest::array::uniform3(finite_or_not()),
            prop::bool::weighted(0.6),
            proptest::array::uniform5(finite_or_not()),
            prop::bool::weighted(0.9),
        ),
        (
            proptest::array::uniform5(0.0f32..=1.0),
            prop::bool::weighted(0.3),
            prop::bool::weighted(0.05),
        ),
        age(),
        prop_oneof![6 => Just(0u64), 2 => 0u64..5_000, 1 => 30_000u64..80_000],
    )
}

fn error_kind() -> impl Strategy<Value = ErrorKind> {
    prop::sample::select(vec![
        ErrorKind::Timeout,
        ErrorKind::BusOff,
        ErrorKind::Bus,
        ErrorKind::LimitViolation,
        ErrorKind::EStop,
        ErrorKind::Protocol,
        ErrorKind::Stale,
        ErrorKind::Fault,
        ErrorKind::Unsupported,
        ErrorKind::Other,
    ])
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]
    /// Every rule over random measured states (inside and up to 5 cm / 0.05 rad outside the
    /// joint limits, jumping or steady), their staleness (fresh, stale, from the future,
    /// missing), time steps (on time, late, gaps of up to 2.4 periods) and fault kinds:
    /// - the base speed limit, and the acceleration limit from the previous output unless
    ///   slowing down;
    /// - arm targets inside the joint limits (each target asked outside them counted), within the rate limit of the previous target (the
    ///   measured position clamped into the limits when there is none), and within the lead of the measured position
    ///   unless they are moving toward it at the full rate;
    /// - a stale, future or missing state stops the base, and so does a non-finite reading
    ///   (`InvalidState`), whose value never reaches a target; a latching fault kind stops
    ///   everything from its tick on with that reason, the others are only counted.
    /// - a missing command within the timeout repeats the previous output unchanged.
    /// The stop hold itself (measured position where the stop began) is checked by
    /// `outputs_stay_in_the_envelope`; a hold outside the joint limits is not bounded here.
    #[test]
    fn every_rule_holds_over_random_states_ages_steps_and_faults(
        ticks in proptest::collection::vec(tick(), 1..80),
        fault in (0usize..100, error_kind()),
    ) {
        const EPS: f32 = 1e-5;
        let cfg = SafetyConfig::HSR;
        let mut s = Safety::new(cfg);
        let (lo, hi) = (HSR.joint_lower.to_array(), HSR.joint_upper.to_array());
        let (vel, lead) = (HSR.joint_velocity.to_array(), HSR.arm_lead.to_array());
        let (speed, accel) = (HSR.base_speed.to_array(), HSR.base_accel);
        let mut now = Instant::from_micros(10_000_000);
        let mut q = Q0;
        // The previous output (time, twist, arm targets), as the layer keeps it.
        let mut prev: Option<(Instant, [f32; 3], Option<[f32; 5]>)> = None;
        let mut latched: Option<ErrorKind> = None;
        let mut asked = [0.0f32; 3];
        for (i, ((twist, same_twist, arm, present), (frac, steady, poison), age, extra)) in
            ticks.iter().enumerate()
        {
            if !same_twist {
                asked = *twist;
            }
            if i == fault.0 {
                s.report(fault.1);
                if fault.1.latches() || fault.1 == ErrorKind::EStop {
                    latched = Some(fault.1);
                }
            }
            if !steady {
                for j in 0..5 {
                    q[j] = (lo[j] - 0.05) + frac[j] * (hi[j] - lo[j] + 0.1);
                }
            }
            // A non-finite reading of one joint, this tick only.
            let mut read = q;
            if *poison {
                read[i % 5] = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY][i % 3];
            }
            let m = match *age {
                Age::Fresh(us) => Some(state(Instant::from_micros(now.as_micros() - us), read)),
                Age::Stale(us) => Some(state(Instant::from_micros(now.as_micros() - us), read)),
                Age::Future(us) => Some(state(now + Duration::from_micros(us), read)),
                Age::Missing => None,
            };
            let c = sp(asked, *arm);
            let clamps_before = s.stats().position_clamps;
            let v = s.gate(now, present.then_some(&c), m.as_ref());
            let tw = v.twist.to_array();
            for k in 0..3 {
                prop_assert!(tw[k].is_finite() && tw[k].abs() <= speed[k] + EPS, "speed {k}: {tw:?}");
            }
            match latched {
                Some(ErrorKind::EStop) => prop_assert_eq!(v.stop, Some(StopReason::EStop)),
                Some(kind) => prop_assert_eq!(v.stop, Some(StopReason::Fault(kind))),
                None if !matches!(age, Age::Fresh(_)) => {
                    let want = if m.is_some() { StopReason::StaleState } else { StopReason::NoState };
                    prop_assert_eq!(v.stop, Some(want), "age {:?}", age);
                }
                None if *poison => prop_assert_eq!(v.stop, Some(StopReason::InvalidState)),
                None => {}
            }
            if let Some(a) = v.arm {
                prop_assert!(a.to_array().iter().all(|x| x.is_finite()), "arm {a:?}");
            }
            if v.stop.is_some() {
                prop_assert!(v.base_stopped());
            } else if !present {
                // Within the command timeout a missing command repeats the last output as it
                // was (it is not limited again against a measurement that moved since).
                let (_, pt, pa) = prev.expect("a repeat follows an output");
                prop_assert_eq!((tw, v.arm.map(|p| p.to_array())), (pt, pa));
            } else {
                let dt = prev.map_or(cfg.period, |(t, ..)| now.saturating_since(t))
                    .min(cfg.period.saturating_mul(2))
                    .as_secs_f32();
                let prev_tw = prev.map_or([0.0; 3], |p| p.1);
                for k in 0..3 {
                    let slowing = tw[k] * prev_tw[k] >= 0.0 && tw[k].abs() <= prev_tw[k].abs();
                    if !slowing {
                        let step = accel[k] * dt * 1.05 + 1e-6;
                        prop_assert!((tw[k] - prev_tw[k]).abs() <= step + EPS,
                            "acceleration {k}: {} → {} in {dt} s", prev_tw[k], tw[k]);
                    }
                }
                let a = v.arm.expect("a passing verdict sends arm targets").to_array();
                let outside = (0..5).filter(|&j| arm[j] < lo[j] || arm[j] > hi[j]).count() as u64;
                prop_assert_eq!(s.stats().position_clamps - clamps_before, outside, "counted");
                // With no previous target the rate counts from the measured position, clamped
                // into the limits (the limit wins over the rate for a reading outside them).
                let prev_arm = prev.and_then(|p| p.2).unwrap_or(q);
                let from: Vec<f32> = (0..5).map(|j| prev_arm[j].clamp(lo[j], hi[j])).collect();
                for j in 0..5 {
                    prop_assert!(a[j] >= lo[j] - EPS && a[j] <= hi[j] + EPS, "limit {j}: {a:?}");
                    let step = vel[j] * dt * 1.05 + 1e-6;
                    prop_assert!((a[j] - from[j]).abs() <= step + EPS,
                        "rate {j}: {} → {} in {dt} s", from[j], a[j]);
                    let off = a[j] - q[j];
                    let toward_at_full_rate = (a[j] - prev_arm[j]).abs() >= step - EPS
                        && (a[j] - prev_arm[j]) * (q[j] - prev_arm[j]) > 0.0;
                    let at_limit = a[j] <= lo[j] + EPS || a[j] >= hi[j] - EPS;
                    prop_assert!(off.abs() <= lead[j] + EPS || toward_at_full_rate || at_limit,
                        "lead {j}: target {} measured {} previous {}", a[j], q[j], prev_arm[j]);
                }
            }
            prev = Some((now, tw, v.arm.map(|p| p.to_array())));
            now += PERIOD + Duration::from_micros(*extra);
        }
    }
}

/// A joint reading a little outside the joint limits (inside the sensor's margin) is held at
/// the limit, so the stop's arm target can be encoded and sent (before, the hold was the raw
/// reading: `ValueOutOfRange` on the lift and no arm target during the stop).
#[test]
fn a_stop_holds_within_the_joint_limits_so_the_hold_can_be_sent() {
    use ramm_hal::can::CanFrame;
    use ramm_hal::protocol::codec::{Message, Packet, encode};
    let outside = [-0.04, 0.02, 0.0, 0.0, 0.0]; // lift below 0, arm flex above 0
    for stop in ["controller", "estop"] {
        let mut s = Safety::new(SafetyConfig::HSR);
        let v = if stop == "controller" {
            s.hold(t(0), Some(&state(t(0), outside)))
        } else {
            s.engage_estop();
            s.gate(t(0), None, Some(&state(t(0), outside)))
        };
        assert!(v.stop.is_some(), "{stop}");
        let arm = v.arm.expect("a hold target");
        let lo = HSR.joint_lower.to_array();
        let hi = HSR.joint_upper.to_array();
        for (i, q) in arm.to_array().into_iter().enumerate() {
            assert!(
                lo[i] <= q && q <= hi[i],
                "{stop}: joint {i} held at {q} outside [{}, {}]",
                lo[i],
                hi[i]
            );
        }
        assert_eq!(arm.to_array()[0], lo[0], "{stop}: the lift is held at its lower limit");
        assert_eq!(arm.to_array()[1], hi[1], "{stop}: the flex is held at its upper limit");
        assert_eq!(s.stats().position_clamps, 1, "{stop}: the clamp is counted");
        let a = Message::ArmCmdA { lift: arm.lift, flex: arm.flex, roll: arm.roll };
        assert!(
            encode::<CanFrame>(&Packet { seq: 0, message: a }).is_ok(),
            "{stop}: the hold encodes"
        );
    }
}
