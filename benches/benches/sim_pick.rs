//! The pick task's simulation cost, one thread: a full env step (post-processing, 4 substeps of
//! servos, forward kinematics and rapier3d, grasp rule, reward) with and without the teacher's
//! observations, against its baseline of 4 raw rapier world steps of the same scene. Throughput
//! is in env steps (or, for the raw world, in rapier steps).
//!
//! The env runs the scripted controller from a level-19 start and resets when an episode ends;
//! the raw world holds a squeezed cube in the air (the contact-heavy phase of an episode).
//!
//! Run: `cargo bench -p ramm-benches --bench sim_pick`.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use ramm_core::action::Gripper;
use ramm_sim::env::pick::reach::{GRASP_HEIGHT, posture};
use ramm_sim::env::pick::world::{PickWorld, Table, max_opening};
use ramm_sim::env::pick::{PickConfig, PickPhysics, PickTask, ScriptedPicker};
use ramm_sim::env::rng::Rng;
use ramm_sim::env::vec_env::{Env, Groups};
use ramm_sim::geometry::{Pose, Vec3};
use ramm_sim::robot::{ArmJoints, Hand, LinkPoses, SUBSTEP_DT, SUBSTEPS, opening_width};
use std::hint::black_box;
use std::sync::Arc;

/// One env under the scripted controller, auto-resetting.
struct Scripted {
    task: PickTask,
    picker: ScriptedPicker,
    rng: Rng,
    episode: u64,
}

impl Scripted {
    fn new() -> Self {
        let mut task = PickTask::new(Arc::new(PickConfig::default()));
        task.set_level(19);
        let mut rng = Rng::for_episode(1, 0, 0);
        task.reset(&mut rng);
        Self { task, picker: ScriptedPicker::new(), rng, episode: 0 }
    }

    fn step(&mut self) -> f32 {
        let a = self.picker.action(&self.task);
        let r = self.task.step(&a, &mut self.rng);
        if r.terminated || r.truncated {
            self.episode += 1;
            self.rng = Rng::for_episode(1, 0, self.episode);
            self.task.reset(&mut self.rng);
            self.picker = ScriptedPicker::new();
        }
        r.reward
    }
}

/// A world with the cube squeezed and lifted 5 cm, and the palm pose holding it.
fn held_world() -> (PickWorld, Pose) {
    let physics = PickPhysics::default();
    let table = Table::at_origin(0.6, 0.8, 0.6);
    let cube = Pose::from_translation(Vec3::new(0.2, 0.0, 0.6 + 0.5 * physics.cube_size));
    let rot = LinkPoses::at(&ArmJoints::new(posture(0.3, std::f32::consts::FRAC_PI_2), 0.0))
        .hand_palm()
        .rotation;
    let palm_at = |tcp: Vec3| Pose::new(tcp - rot * Vec3::new(0.0, 0.0, 0.065), rot);
    let grasp = cube.translation + Vec3::Z * GRASP_HEIGHT;
    let mut w = PickWorld::new(&physics, table, &cube, &palm_at(grasp), max_opening());
    let mut hand = Hand::new();
    for k in 0..240 {
        hand.step(Gripper::Close, SUBSTEP_DT);
        let lift = 0.05 * ((k as f32 - 180.0) / 60.0).clamp(0.0, 1.0);
        w.drive(&palm_at(grasp + Vec3::Z * lift), opening_width(hand.angle()));
        w.step();
    }
    (w, palm_at(grasp + Vec3::Z * 0.05))
}

fn sim_pick(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim_pick");
    g.throughput(Throughput::Elements(1));
    let mut env = Scripted::new();
    g.bench_function(BenchmarkId::new("env_step", "scripted"), |b| {
        b.iter(|| black_box(env.step()))
    });

    let mut env = Scripted::new();
    let (mut actor, mut critic) =
        (vec![0.0; env.task.dims().actor], vec![0.0; env.task.dims().critic]);
    g.bench_function(BenchmarkId::new("env_step+teacher_obs", "scripted"), |b| {
        b.iter(|| {
            let r = env.step();
            env.task.observe(Groups::TEACHER, &mut env.rng, &mut actor, &mut critic, &mut []);
            black_box((r, actor[0], critic[0]))
        })
    });

    let (mut w, palm) = held_world();
    g.bench_function(BenchmarkId::new("rapier_4_substeps", "held cube"), |b| {
        b.iter(|| {
            for _ in 0..SUBSTEPS {
                w.drive(&palm, 0.0);
                w.step();
            }
            black_box(w.cube_pose())
        })
    });

    let (mut w, palm) = held_world();
    g.bench_function(BenchmarkId::new("rapier_world_step", "held cube"), |b| {
        b.iter(|| {
            w.drive(&palm, 0.0);
            w.step();
            black_box(w.cube_pose())
        })
    });
    g.finish();
}

criterion_group!(benches, sim_pick);
criterion_main!(benches);
