//! The navigation task end to end: scripted controller success, determinism across thread
//! counts, observation layouts, terminations.

use ramm_core::obs::{self, nav};
use ramm_sim::env::config::NavConfig;
use ramm_sim::env::nav::{NavOutcome, NavTask, scripted_action};
use ramm_sim::env::rng::Rng;
use ramm_sim::env::vec_env::{Env, Groups, VecEnv};
use ramm_sim::geometry::Tag;

/// Runs the scripted controller for `episodes` episodes at curriculum `level`; returns
/// (successes, cylinder hits, environment hits, time-outs).
fn scripted(level: u32, episodes: u64) -> [u32; 4] {
    let cfg = std::sync::Arc::new(NavConfig::default());
    let mut counts = [0u32; 4];
    for ep in 0..episodes {
        let mut task = NavTask::new(cfg.clone());
        task.set_level(level);
        let mut rng = Rng::for_episode(11, 0, ep);
        task.reset(&mut rng);
        loop {
            let a = scripted_action(&task);
            let r = task.step(&a, &mut rng);
            if r.terminated || r.truncated {
                break;
            }
        }
        let k = match task.outcome() {
            NavOutcome::Success => 0,
            NavOutcome::HitCylinder => 1,
            NavOutcome::HitEnvironment => 2,
            NavOutcome::TimeOut | NavOutcome::Running => 3,
        };
        counts[k] += 1;
    }
    counts
}

#[test]
fn scripted_controller_solves_the_task() {
    let low = scripted(0, 30);
    let top = scripted(9, 30);
    eprintln!(
        "scripted nav, 30 episodes: level 0 {low:?}, level 9 {top:?} (success, cylinder, env, time-out)"
    );
    assert!(low[0] >= 20, "level 0: {low:?}");
    assert!(top[0] >= 12, "top level: {top:?}");
}

fn trace(threads: usize, groups: Groups) -> Vec<u32> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut v = VecEnv::new(NavTask::many(&NavConfig::default(), 6), 42, groups);
        let mut out = Vec::new();
        for k in 0..40 {
            let actions: Vec<f32> =
                (0..6 * 8).map(|i| (((i * 7 + k * 3) % 11) as f32 / 5.0 - 1.0) * 0.8).collect();
            v.step(&actions);
            out.extend(
                v.actor_obs()
                    .iter()
                    .chain(v.critic_obs())
                    .chain(v.student_obs())
                    .chain(v.rewards())
                    .map(|x| x.to_bits()),
            );
            out.extend(v.terminated().iter().map(|&b| u32::from(b)));
        }
        out
    })
}

#[test]
fn same_seed_gives_identical_bits_at_one_and_two_threads() {
    assert_eq!(trace(1, Groups::TEACHER), trace(2, Groups::TEACHER));
    assert_eq!(trace(1, Groups::STUDENT), trace(2, Groups::STUDENT));
}

#[test]
fn observation_groups_follow_the_core_layouts() {
    let cfg = NavConfig::default();
    let v =
        VecEnv::new(NavTask::many(&cfg, 3), 1, Groups { actor: true, critic: true, student: true });
    let d = v.dims();
    assert_eq!((d.actor, d.critic, d.student, d.action), (168, 167, 5091, 8));
    let betas = v.betas();
    for (i, &beta) in betas.iter().enumerate() {
        let a = &v.actor_obs()[i * 168..(i + 1) * 168];
        let s = &v.student_obs()[i * 5091..(i + 1) * 5091];
        let c = &v.critic_obs()[i * 167..(i + 1) * 167];
        assert_eq!(a[nav::BETA.start], beta);
        assert_eq!(s[nav::BETA.start], beta);
        assert!((cfg.beta.min..=cfg.beta.max).contains(&beta));
        // The EE target block is noise-free, so actor and critic agree on it exactly.
        assert_eq!(a[nav::EE_TARGET.range()], c[nav::EE_TARGET.range()]);
        let depth = &s[nav::STUDENT_PROPRIO..];
        assert!(depth.iter().all(|&x| (obs::DEPTH_MIN - 0.1..=obs::DEPTH_MAX + 0.1).contains(&x)));
        // Flat floor under the scan reads −0.5 (IsaacLab's offset) for most rays.
        let scan = &c[nav::CRITIC_SCAN.range()];
        assert!(scan.iter().filter(|&&h| (h + 0.5).abs() < 1e-4).count() > 30, "{scan:?}");
    }
}

/// The critic's scan is the actor's (noise-free, the same grid) by default; with
/// `critic_scan_ahead = 0` its grid is centred on the base, so it differs wherever something
/// stands beside or behind the base, while the actor's scan stays the authors'.
#[test]
fn the_critic_scan_follows_its_own_grid() {
    let groups = Groups { actor: true, critic: true, student: false };
    let scans = |cfg: &NavConfig| {
        let v = VecEnv::new(NavTask::many(cfg, 16), 5, groups);
        let a: Vec<f32> = (0..16)
            .flat_map(|i| v.actor_obs()[i * 168 + nav::TEACHER_PROPRIO..(i + 1) * 168].to_vec())
            .collect();
        let c: Vec<f32> = (0..16)
            .flat_map(|i| v.critic_obs()[i * 167..][nav::CRITIC_SCAN.range()].to_vec())
            .collect();
        (a, c)
    };
    let (a, c) = scans(&NavConfig::default());
    assert_eq!(a, c, "by default the critic scans the actor's grid");
    let centred = NavConfig { critic_scan_ahead: 0.0, ..NavConfig::default() };
    let (a0, c0) = scans(&centred);
    assert_eq!(a0, a, "the actor's scan does not move with the critic's grid");
    assert_ne!(c0, c, "a grid centred on the base reads other cells in some of 16 rooms");
    assert!(NavConfig { critic_scan_ahead: 2.5, ..NavConfig::default() }.validate().is_err());
}

#[test]
fn driving_into_a_wall_terminates_with_a_collision() {
    let cfg = std::sync::Arc::new(NavConfig { obstacles: [0, 0], ..NavConfig::default() });
    let mut task = NavTask::new(cfg);
    let mut rng = Rng::for_episode(3, 0, 0);
    task.reset(&mut rng);
    let mut ended = None;
    for _ in 0..450 {
        let r = task.step(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], &mut rng);
        if r.terminated || r.truncated {
            ended = Some(r);
            break;
        }
    }
    // In seed 3's room full speed ahead ends at the wall before the goal or the time limit; the
    // collision, its termination and its penalty are asserted every time (the old form also
    // accepted a success and then checked nothing).
    let r = ended.expect("the episode ends");
    assert_eq!(task.outcome(), NavOutcome::HitEnvironment, "{r:?}");
    assert!(r.terminated && !r.truncated && !r.success && r.reward < 0.0, "{r:?}");
    // The contact names the link (here the hand, held ahead of the base, reaches the wall
    // first), what it hit and where that stands.
    let c = task.contact().expect("a hit has its contact");
    assert_eq!(c.tag, Tag::Wall, "{c:?}");
    assert!(c.link > 0 && c.link < task.robot_primitives().len(), "an arm link: {c:?}");
    assert!(c.centre.is_some(), "a wall has a centre: {c:?}");
    task.reset(&mut rng);
    assert_eq!(task.contact(), None, "a new episode has no contact");
}

#[test]
fn an_arm_link_on_the_floor_is_a_contact_with_the_floor() {
    let cfg = std::sync::Arc::new(NavConfig { obstacles: [0, 0], ..NavConfig::default() });
    let mut task = NavTask::new(cfg);
    let mut rng = Rng::for_episode(3, 0, 0);
    task.reset(&mut rng);
    // Base still; lift down, arm and wrist flexed down as far as they go.
    let mut contact = None;
    for _ in 0..450 {
        let r = task.step(&[0.0, 0.0, 0.0, -1.0, -1.0, 0.0, -1.0, 0.0], &mut rng);
        if r.terminated || r.truncated {
            contact = task.contact();
            break;
        }
    }
    let c = contact.expect("the hand reaches the floor");
    assert_eq!(task.outcome(), NavOutcome::HitEnvironment);
    assert!(c.link != 0 && c.tag == Tag::Floor && c.centre.is_none(), "{c:?}");
}
