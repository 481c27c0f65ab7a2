//! The pick task: grasp physics, the grasp rule, reward terms, the curriculum, configuration
//! errors, determinism, observations, and the scripted controller's success rate.

use std::f32::consts::FRAC_PI_2;
use std::sync::Arc;

use ramm_core::action::Gripper;
use ramm_core::obs::{self, PICK_ACTIONS, pick};
use ramm_sim::env::pick::config::{PickConfig, PickPhysics};
use ramm_sim::env::pick::reach::{GRASP_HEIGHT, posture};
use ramm_sim::env::pick::reward::{PickStepFacts, PickThresholds, pick_terms};
use ramm_sim::env::pick::world::{
    FingerContact, PickWorld, Table, finger_grasps, grasp_rule, max_opening,
};
use ramm_sim::env::pick::{GraspRule, PickOutcome, PickTask, ScriptedPicker};
use ramm_sim::env::rng::Rng;
use ramm_sim::env::vec_env::{Env, Groups, VecEnv};
use ramm_sim::geometry::{Pose, Vec3};
use ramm_sim::robot::{ArmJoints, Hand, LinkPoses, SUBSTEP_DT, opening_width};

/// Control period (the default reward Δt).
const DT: f32 = 1.0 / 30.0;

// ------------------------------------------------------------------------------------ physics

/// A palm pose that puts the TCP at `tcp` with the side-grasp orientation (palm z along +x,
/// fingers opening along ±y).
fn side_palm(tcp: Vec3) -> Pose {
    let rot = LinkPoses::at(&ArmJoints::new(posture(0.3, FRAC_PI_2), 0.0)).hand_palm().rotation;
    Pose::new(tcp - rot * Vec3::new(0.0, 0.0, 0.065), rot)
}

/// What the scripted grasp–lift–hold–carry of [`grasp_lift_hold_carry`] measured.
#[derive(Debug)]
struct Carry {
    /// Largest cube displacement in the palm frame during the hold and the carry (m).
    slip: f32,
    /// Deepest pad penetration into the cube during the hold and the carry (m).
    penetration: f32,
    /// Steps of the hold and the carry on which the grasp rule held, and all of them.
    rule: (u32, u32),
    /// Smallest and largest finger force during the hold and the carry (N).
    force: (f32, f32),
    /// Largest angle between a finger force and its opening direction (deg).
    angle: f32,
    /// Cube poses, every substep.
    trace: Vec<Pose>,
}

/// The §2.2a recipe on the task's world, palm driven directly at 120 Hz: approach (0–0.5 s),
/// close (0.5–2 s, the hand servo), lift 0.2 m (2–3 s), hold (3–4 s), carry sideways
/// accelerating at 1.6 m/s² to 0.5 m/s (4–5 s). Table top `top`.
fn grasp_lift_hold_carry(physics: &PickPhysics, top: f32) -> Carry {
    let table = Table::at_origin(0.6, 0.8, top);
    let cube = Pose::from_translation(Vec3::new(0.2, 0.0, top + 0.5 * physics.cube_size));
    let grasp = cube.translation + Vec3::Z * GRASP_HEIGHT;
    let start = grasp - Vec3::X * 0.12;
    let mut w = PickWorld::new(physics, table, &cube, &side_palm(start), max_opening());
    let mut hand = Hand::new();
    let (mut y, mut vy) = (0.0f32, 0.0f32);
    let mut reference = None;
    let mut out = Carry {
        slip: 0.0,
        penetration: 0.0,
        rule: (0, 0),
        force: (f32::INFINITY, 0.0),
        angle: 0.0,
        trace: Vec::new(),
    };
    for k in 0..600 {
        let t = k as f32 * SUBSTEP_DT;
        let mut tcp = if t < 0.5 { start + (grasp - start) * (t / 0.5) } else { grasp };
        hand.step(if t < 0.5 { Gripper::Open } else { Gripper::Close }, SUBSTEP_DT);
        tcp.z += 0.2 * ((t - 2.0) / 1.0).clamp(0.0, 1.0);
        if t >= 4.0 {
            vy = (vy + 1.6 * SUBSTEP_DT).min(0.5);
            y += vy * SUBSTEP_DT;
        }
        tcp.y += y;
        w.drive(&side_palm(tcp), opening_width(hand.angle()));
        w.step();
        out.trace.push(w.cube_pose());
        if t >= 3.0 {
            let c = w.finger_contacts();
            let in_palm = w.palm_pose().inverse().transform_point(w.cube_pose().translation);
            let r = *reference.get_or_insert(in_palm);
            out.slip = out.slip.max((in_palm - r).length());
            for f in &c {
                out.penetration = out.penetration.max(f.penetration);
                out.force = (out.force.0.min(f.force.length()), out.force.1.max(f.force.length()));
                out.angle = out.angle.max(f.angle().to_degrees());
            }
            out.rule.1 += 1;
            out.rule.0 += u32::from(grasp_rule(&c, &GraspRule::default()));
        }
    }
    out
}

/// docs/reference/simulation.md §4 test 1: the grasp holds through lift, hold and a 0.5 m/s carry
/// with the default contact tuning, at a low and a high table.
#[test]
fn scripted_grasp_lift_hold_carry_holds() {
    let physics = PickPhysics::default();
    for top in [0.4, 0.8] {
        let c = grasp_lift_hold_carry(&physics, top);
        println!(
            "top {top}: slip {:.2} mm, penetration {:.2} mm, rule {}/{}, force {:.1}–{:.1} N, \
             angle ≤ {:.1}°",
            c.slip * 1e3,
            c.penetration * 1e3,
            c.rule.0,
            c.rule.1,
            c.force.0,
            c.force.1,
            c.angle
        );
        assert!(c.slip < 0.002, "slip {} m", c.slip);
        assert!(c.penetration < 0.006, "penetration {} m", c.penetration);
        assert_eq!(c.rule.0, c.rule.1, "the grasp rule holds on every step");
        let f = physics.grip_force;
        assert!(c.force.0 > 0.5 * f && c.force.1 < 1.6 * f, "forces {:?}", c.force);
        assert!(c.angle < 10.0, "angle {}", c.angle);
        let held = c.trace.last().unwrap().translation.z;
        assert!(held > top + 0.2, "the cube was lifted 0.2 m: z {held}");
    }
}

/// rapier's default contacts (30 Hz, 5 mm allowed error) sink the grip deeper: the tuning
/// matters.
#[test]
fn default_contact_softness_sinks_deeper() {
    let tuned = grasp_lift_hold_carry(&PickPhysics::default(), 0.6);
    let soft = PickPhysics { contact_hz: 30.0, allowed_linear_error: 0.005, ..Default::default() };
    let soft = grasp_lift_hold_carry(&soft, 0.6);
    assert!(soft.penetration > 2.0 * tuned.penetration, "{soft:?} vs {tuned:?}");
}

#[test]
fn grasp_rule_needs_both_fingers() {
    let rule = GraspRule::default();
    let contact = |force: Vec3, opening: Vec3| FingerContact { force, opening, penetration: 0.0 };
    let (l, r) = (Vec3::NEG_Y, Vec3::Y);
    let squeeze = [contact(Vec3::new(0.0, -10.0, 0.0), l), contact(Vec3::new(0.0, 10.0, 0.0), r)];
    assert!(grasp_rule(&squeeze, &rule));
    let one = [contact(Vec3::ZERO, l), squeeze[1]];
    assert!(finger_grasps(&one[1], &rule) && !grasp_rule(&one, &rule), "one finger is not a grasp");
    let weak = [contact(Vec3::new(0.0, -0.4, 0.0), l), squeeze[1]];
    assert!(!grasp_rule(&weak, &rule), "0.4 N < F_min");
    // 84° from the opening direction passes, 86° does not.
    for (deg, want) in [(84.0f32, true), (86.0, false)] {
        let a = deg.to_radians();
        let f = Vec3::new(10.0 * a.sin(), -10.0 * a.cos(), 0.0);
        assert_eq!(grasp_rule(&[contact(f, l), squeeze[1]], &rule), want, "{deg}°");
    }
    let pushing_closed = [contact(Vec3::new(0.0, 10.0, 0.0), l), squeeze[1]];
    assert!(!grasp_rule(&pushing_closed, &rule), "a force that closes the finger is no grasp");
}

/// In the physics: one pad pushes the cube across the table with the hand open; that pad alone
/// passes its half of the rule and the grasp flag stays false.
#[test]
fn pushing_with_one_finger_is_not_a_grasp() {
    let physics = PickPhysics::default();
    let table = Table::at_origin(0.6, 0.8, 0.6);
    let cube = Pose::from_translation(Vec3::new(0.2, 0.0, 0.6 + 0.5 * physics.cube_size));
    // The cube between the open pads, 6 mm from the left pad's inner face (the left pad opens
    // towards palm −y, which is world +y in the side-grasp pose).
    let mut tcp = cube.translation + Vec3::new(0.0, -0.025, GRASP_HEIGHT);
    let mut w = PickWorld::new(&physics, table, &cube, &side_palm(tcp), max_opening());
    let mut one_finger_steps = 0;
    for _ in 0..120 {
        tcp.y -= 0.1 * SUBSTEP_DT;
        w.drive(&side_palm(tcp), max_opening());
        w.step();
        let [left, right] = w.finger_contacts();
        if finger_grasps(&left, &GraspRule::default()) && right.force == Vec3::ZERO {
            one_finger_steps += 1;
        }
        assert!(!w.grasped(&GraspRule::default()));
    }
    assert!(one_finger_steps > 50, "the left pad pushed the cube: {one_finger_steps} steps");
    assert!(w.cube_pose().translation.y < -0.05, "the cube moved: {:?}", w.cube_pose());
}

#[test]
fn dropped_and_displaced_checks() {
    let physics = PickPhysics::default();
    let table = Table::at_origin(0.6, 0.8, 0.6);
    let h = 0.5 * physics.cube_size;
    // A cube placed just past the near edge falls to the floor.
    let cube = Pose::from_translation(Vec3::new(-0.06, 0.0, 0.6 + h));
    let palm = side_palm(Vec3::new(-0.8, 0.0, 1.2));
    let mut w = PickWorld::new(&physics, table, &cube, &palm, max_opening());
    assert!(!w.dropped(0.05));
    for _ in 0..120 {
        w.drive(&palm, max_opening());
        w.step();
    }
    assert!(w.dropped(0.05), "fell: {:?}", w.cube_pose());
    assert!(w.displacement_xy() < 0.3, "it fell roughly straight down");
    // The base–table test is planar.
    assert!(table.overlaps_disc(-0.2, 0.0, 0.22));
    assert!(!table.overlaps_disc(-0.23, 0.0, 0.22));
    assert!(!table.overlaps_disc(-0.16, 0.56, 0.22), "the corner is rounded by the disc");
}

// ------------------------------------------------------------------------------------ rewards

fn term(cfg: &PickConfig, f: &PickStepFacts, name: &str) -> f32 {
    let th = PickThresholds::PAPER;
    pick_terms(&cfg.reward, f, &th, DT).get(name).unwrap()
}

fn close(a: f32, b: f32) -> bool {
    (a - b).abs() <= 1e-6 * (1.0 + b.abs())
}

#[test]
fn each_reward_term_on_hand_built_states() {
    let c = PickConfig::default();
    let base = PickStepFacts { ee_obj_dist: 1.0, obj_goal_dist: 1.0, ..Default::default() };
    let f = |g: &dyn Fn(&mut PickStepFacts)| {
        let mut f = base;
        g(&mut f);
        f
    };
    // EE–object: 1 − tanh(5 d), weight 1.
    assert!(close(term(&c, &f(&|f| f.ee_obj_dist = 0.0), "ee_object"), DT));
    assert!(close(term(&c, &f(&|f| f.ee_obj_dist = 0.2), "ee_object"), DT * (1.0 - 1f32.tanh())));
    // Grasp: weight 5.
    assert!(close(term(&c, &f(&|f| f.grasped = true), "grasp"), DT * 5.0));
    assert_eq!(term(&c, &base, "grasp"), 0.0);
    // Obj–goal: 1 − tanh(d), weight 5, ungated.
    assert!(close(term(&c, &base, "obj_goal"), DT * 5.0 * (1.0 - 1f32.tanh())));
    let th = PickThresholds { obj_goal_requires_grasp: true, ..PickThresholds::PAPER };
    assert_eq!(pick_terms(&c.reward, &base, &th, DT).get("obj_goal"), Some(0.0), "gated");
    // Static velocity: only within 0.25 m of the goal, falling with arm and base speed.
    let placed = f(&|f| {
        f.obj_goal_dist = 0.2;
        f.arm_vel = 1.0;
        f.base_vel = 0.5;
    });
    let want = DT * 10.0 * (1.0 - (1.5f32 / 3.0).tanh());
    assert!(close(term(&c, &placed, "static_vel"), want));
    assert_eq!(term(&c, &f(&|f| f.obj_goal_dist = 0.26), "static_vel"), 0.0);
    // Pick success: within 0.15 m and slower than 1.5 m/s, weight 20.
    assert!(close(term(&c, &f(&|f| f.obj_goal_dist = 0.1), "pick_success"), DT * 20.0));
    let fast = f(&|f| {
        f.obj_goal_dist = 0.1;
        f.obj_speed = 1.6;
    });
    assert_eq!(term(&c, &fast, "pick_success"), 0.0);
    assert_eq!(term(&c, &f(&|f| f.obj_goal_dist = 0.16), "pick_success"), 0.0);
    // Termination −20; penalties linear in their magnitudes.
    assert!(close(term(&c, &f(&|f| f.terminated = true), "termination"), DT * -20.0));
    assert_eq!(term(&c, &base, "termination"), 0.0);
    let moving = f(&|f| {
        f.action_rate = 2.0;
        f.arm_vel = 3.0;
        f.base_vel = 0.5;
    });
    assert!(close(term(&c, &moving, "action_rate"), DT * -1e-4 * 2.0));
    assert!(close(term(&c, &moving, "arm_vel"), DT * -0.03 * 3.0));
    assert!(close(term(&c, &moving, "base_vel"), DT * -0.01 * 0.5));
    let t = pick_terms(&c.reward, &moving, &PickThresholds::PAPER, DT);
    assert_eq!(t.total(), t.0.iter().sum::<f32>());
}

#[test]
fn reward_schedule_follows_the_paper() {
    let c = PickConfig::default();
    // The paper's iterations are of 4096 envs × 48 steps; the schedule counts env-steps.
    let it = |n: u64| n * 4096 * 48;
    assert_eq!((c.weights_at(it(300) - 1).arm_vel, c.weights_at(it(300)).arm_vel), (-0.03, -0.1));
    assert_eq!(
        (c.weights_at(it(3500) - 1).action_rate, c.weights_at(it(3500)).action_rate),
        (-1e-4, -1.0)
    );
    assert_eq!(c.weights_at(it(10_000)).arm_vel, -0.1);
    let mut t = PickTask::new(Arc::new(c));
    t.set_env_steps(it(3500));
    t.reset(&mut Rng::for_episode(0, 0, 0));
    let a = [1.0; PICK_ACTIONS];
    t.step(&a, &mut Rng::for_episode(0, 0, 0));
    let rate = t.terms().get("action_rate").unwrap();
    assert!(close(rate, -DT * (PICK_ACTIONS as f32).sqrt()), "weight −1: {rate}");
}

/// The reward Δt is the control period by default; the paper's printed 1/120 s is a switch.
#[test]
fn reward_dt_switch_scales_by_a_quarter() {
    let run = |control: bool| {
        let cfg = PickConfig { reward_dt_is_control_period: control, ..Default::default() };
        let mut t = PickTask::new(Arc::new(cfg));
        let mut rng = Rng::for_episode(3, 0, 0);
        t.reset(&mut rng);
        t.step(&[0.0; PICK_ACTIONS], &mut rng).reward
    };
    let (a, b) = (run(true), run(false));
    assert!(a > 0.0 && close(b, 0.25 * a), "{a} vs {b}");
}

// ------------------------------------------------------------------------------------ curriculum

/// Runs one episode at `level` with `policy`; returns the level of the next episode.
fn episode_then_level(level: u32, policy: &mut dyn FnMut(&PickTask) -> [f32; PICK_ACTIONS]) -> u32 {
    let mut t = PickTask::new(Arc::new(PickConfig::default()));
    t.set_level(level);
    let mut rng = Rng::for_episode(5, 0, 0);
    t.reset(&mut rng);
    loop {
        let a = policy(&t);
        let r = t.step(&a, &mut rng);
        if r.terminated || r.truncated {
            t.end_episode(r.success, &mut rng);
            return t.level();
        }
    }
}

#[test]
fn curriculum_rises_on_grasp_and_falls_on_no_grasp_or_termination() {
    let mut picker = ScriptedPicker::new();
    assert_eq!(episode_then_level(5, &mut |t| picker.action(t)), 6, "grasped");
    // Open hand, no motion: a time-out without a grasp.
    let mut open = [0.0; PICK_ACTIONS];
    open[PICK_ACTIONS - 1] = 1.0;
    assert_eq!(episode_then_level(5, &mut |_| open), 4, "no grasp");
    // Grasp first, then drive the base into the table: terminated, so down.
    let mut picker = ScriptedPicker::new();
    let mut ram = |t: &PickTask| {
        let mut a = picker.action(t);
        if t.episode().grasped_ever {
            a[0] = 1.0;
        }
        a
    };
    assert_eq!(episode_then_level(5, &mut ram), 4, "grasped but terminated");
    assert_eq!(episode_then_level(0, &mut |_| open), 0, "floored at 0");
}

#[test]
fn difficulty_scales_the_start() {
    let start = |level: u32, ep: u64| {
        let mut t = PickTask::new(Arc::new(PickConfig::default()));
        t.set_level(level);
        t.reset(&mut Rng::for_episode(9, 0, ep));
        let arm = *t.robot().arm.positions();
        (t.episode().start_ee_obj_dist, arm[2], t.world().cube_start().y)
    };
    for ep in 0..8 {
        let (d, roll, y) = start(0, ep);
        assert!((d - GRASP_HEIGHT).abs() < 1e-3, "level 0: hand at the grasp point ({d})");
        assert_eq!((roll, y), (0.0, 0.0), "level 0: no perturbation");
    }
    let top: Vec<_> = (0..16).map(|ep| start(19, ep)).collect();
    assert!(top.iter().any(|s| s.0 > 0.2), "top level: far starts");
    assert!(top.iter().any(|s| s.1.abs() > 0.1), "top level: perturbed joints");
    assert!(top.iter().any(|s| s.2.abs() > 0.05), "top level: perturbed cube");
    assert!(top.iter().all(|s| s.2.abs() <= 0.2 + 1e-6));
}

// ------------------------------------------------------------------------------------ config

#[test]
fn malformed_pick_configs_give_clear_errors() {
    let err = |text: &str| PickConfig::from_toml(text).unwrap_err().to_string();
    assert!(err("episode_stepz = 3").contains("episode_stepz"));
    assert!(err("levels = 0").contains("levels"));
    assert!(err("table_top = [0.8, 0.4]").contains("table_top"));
    assert!(err("table_top = [0.1, 0.4]").contains("reach"));
    assert!(err("[grasp]\nmax_angle_deg = 0.0").contains("max_angle_deg"));
    assert!(err("[physics]\ncube_mas = 0.3").contains("cube_mas"));
    assert!(err("[physics]\ncube_size = 0.2").contains("cube_size"));
    assert!(err("[physics]\nsolver_iterations = 0").contains("solver_iterations"));
    assert!(err("success_radius = \"far\"").contains("success_radius"));
    assert!(
        err("[[schedule]]\nenv_steps = 1\nterm = \"arm_velocity\"\nweight = 1.0")
            .contains("arm_velocity")
    );
    // Schedules count env-steps; a schedule written in iterations is refused by name.
    assert!(
        err("[[schedule]]\niteration = 300\nterm = \"arm_vel\"\nweight = -0.1")
            .contains("iteration")
    );
    assert!(err("[beta]\ndistortion = \"cvar\"\nmin = 0.0\nmax = 1.0").contains("CVaR"));
    let c = PickConfig::from_toml("episode_steps = 150\n[reward]\ngrasp = 2.0").unwrap();
    assert_eq!((c.episode_steps, c.reward.grasp, c.reward.pick_success), (150, 2.0, 20.0));
    assert_eq!(c.schedule.len(), 2, "the paper's schedule by default");
}

// ------------------------------------------------------------------------------------ determinism

fn cube_trace(seed: u64) -> Vec<u32> {
    let mut t = PickTask::new(Arc::new(PickConfig::default()));
    t.set_level(12);
    let mut rng = Rng::for_episode(seed, 0, 0);
    t.reset(&mut rng);
    let mut picker = ScriptedPicker::new();
    let mut bits = Vec::new();
    for _ in 0..120 {
        let a = picker.action(&t);
        let r = t.step(&a, &mut rng);
        let p = t.world().cube_pose();
        bits.extend(p.translation.to_array().map(f32::to_bits));
        bits.extend(p.rotation.to_array().map(f32::to_bits));
        bits.push(r.reward.to_bits());
    }
    bits
}

#[test]
fn same_seed_gives_a_bit_identical_cube_trajectory() {
    let a = cube_trace(21);
    assert_eq!(a, cube_trace(21));
    assert_ne!(a, cube_trace(22));
}

fn vec_rollout(threads: usize) -> Vec<u32> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut v = VecEnv::new(PickTask::many(&PickConfig::default(), 4), 3, Groups::TEACHER);
        let mut trace = Vec::new();
        for k in 0..20 {
            let actions: Vec<f32> =
                (0..4 * PICK_ACTIONS).map(|i| ((i * 7 + k * 3) % 11) as f32 / 5.0 - 1.0).collect();
            v.step(&actions);
            trace.extend(
                v.actor_obs().iter().chain(v.critic_obs()).chain(v.rewards()).map(|x| x.to_bits()),
            );
        }
        trace
    })
}

#[test]
fn vec_env_is_bit_identical_at_one_and_two_threads() {
    assert_eq!(vec_rollout(1), vec_rollout(2));
}

// ------------------------------------------------------------------------------------ observations

#[test]
fn observation_layouts_and_noise() {
    let cfg = PickConfig::default();
    let mut t = PickTask::new(Arc::new(cfg.clone()));
    let d = t.dims();
    assert_eq!((d.actor, d.critic, d.student, d.action), (171, 170, 5095, 9));
    let mut rng = Rng::for_episode(4, 0, 0);
    t.reset(&mut rng);
    let mut picker = ScriptedPicker::new();
    let (mut saw_grasp, mut saw_visible) = (false, false);
    for _ in 0..40 {
        let a = picker.action(&t);
        t.step(&a, &mut rng);
        let (mut actor, mut critic, mut student) =
            (vec![0.0; 171], vec![0.0; 170], vec![0.0; 5095]);
        let all = Groups { actor: true, critic: true, student: true };
        t.observe(all, &mut rng, &mut actor, &mut critic, &mut student);
        let grasp = if t.grasped() { 1.0 } else { 0.0 };
        saw_grasp |= t.grasped();
        assert_eq!(actor[pick::GRASP.start], grasp);
        assert_eq!(critic[pick::OBJ_GOAL_DIST.end()], grasp, "the grasp flag sits in β's slot");
        assert_eq!(actor[pick::BETA.start], t.beta());
        assert_eq!(student[pick::BETA.start], t.beta());
        assert_eq!(student[..pick::STUDENT_PROPRIO], actor[..pick::STUDENT_PROPRIO]);
        // The critic's object is the true one, in the base frame.
        let base = t.robot().base.world_pose();
        let cube = base.inverse().transform_point(t.world().cube_pose().translation);
        let crit = Vec3::from_slice(&critic[pick::OBJ_MASKED.range()]);
        assert!((crit - cube).length() < 1e-5);
        let state = t.robot().state(t.links());
        for (j, &q) in state.joint_pos.iter().enumerate() {
            assert_eq!(critic[obs::common::JOINT_POS.start + j], q);
            assert!((actor[obs::common::JOINT_POS.start + j] - q).abs() <= cfg.proprio_noise);
        }
        let seen = Vec3::from_slice(&actor[pick::OBJ_MASKED.range()]);
        if t.cube_visible() {
            saw_visible = true;
            assert_eq!(actor[pick::OBJ_VISIBLE.start], 1.0);
            assert!((seen - cube).abs().max_element() <= cfg.object_noise + 1e-6);
        } else {
            assert_eq!((actor[pick::OBJ_VISIBLE.start], seen), (0.0, Vec3::ZERO));
        }
        assert_eq!(critic[pick::OBJ_VISIBLE.start], actor[pick::OBJ_VISIBLE.start]);
    }
    assert!(saw_grasp && saw_visible, "the head camera sees the cube on the table");
}

// ------------------------------------------------------------------------------------ scripted

/// Success does not end a pick episode: it is truncated at the time-out with `success` set.
#[test]
fn success_does_not_terminate_the_episode() {
    let cfg = PickConfig { episode_steps: 90, ..Default::default() };
    let mut t = PickTask::new(Arc::new(cfg));
    let mut rng = Rng::for_episode(1, 0, 0);
    t.reset(&mut rng);
    let mut picker = ScriptedPicker::new();
    for step in 1..=90 {
        let a = picker.action(&t);
        let r = t.step(&a, &mut rng);
        assert!(!r.terminated);
        assert_eq!(r.truncated, step == 90);
        if step == 90 {
            assert!(r.success && t.outcome() == PickOutcome::TimeOut);
        }
    }
    assert!(t.episode().success_steps > 20, "{:?}", t.episode());
}

/// The scripted controller at the top curriculum level. Measured (release): 100 episodes at
/// each of levels 0, 10 and 19 (seed 7) and 500 at each of levels 5 and 19 (seed 23) all
/// grasped, lifted and held the cube at the goal, with no termination. The test runs
/// `RAMM_PICK_EPISODES` (default 8) episodes, each stopped 15 steps after the cube first reaches
/// the goal; the thresholds leave room below the measured 100%.
#[test]
fn scripted_controller_solves_the_task() {
    let n: u64 = std::env::var("RAMM_PICK_EPISODES").ok().and_then(|s| s.parse().ok()).unwrap_or(8);
    let cfg = Arc::new(PickConfig::default());
    let (mut grasped, mut lifted, mut placed, mut failed) = (0, 0, 0, 0);
    for ep in 0..n {
        let mut t = PickTask::new(cfg.clone());
        t.set_level(cfg.levels - 1);
        let mut rng = Rng::for_episode(17, 0, ep);
        t.reset(&mut rng);
        let mut picker = ScriptedPicker::new();
        loop {
            let a = picker.action(&t);
            let r = t.step(&a, &mut rng);
            let e = t.episode();
            let done_early = e.first_success.is_some_and(|s| e.steps >= s + 15);
            if r.terminated || r.truncated || done_early {
                failed += u32::from(r.terminated);
                break;
            }
        }
        let e = t.episode();
        grasped += u32::from(e.grasped_ever);
        lifted += u32::from(e.lifted_ever);
        placed += u32::from(e.first_success.is_some());
    }
    println!(
        "scripted, top level, {n} episodes: grasp {grasped}, lift {lifted}, at goal {placed}, terminated {failed}"
    );
    let rate = |k: u32| k as f32 / n as f32;
    assert!(rate(grasped) >= 0.85 && rate(lifted) >= 0.85, "grasp {grasped}, lift {lifted} of {n}");
    assert!(rate(placed) >= 0.8, "at goal {placed} of {n}");
    assert!(rate(failed) <= 0.15, "terminated {failed} of {n}");
}
