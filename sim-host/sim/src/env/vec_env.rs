//! The vectorised env: N independent envs stepped in parallel over flat buffers.
//!
//! - **Buffers.** Observations of each group are `N × dim` row-major `f32` buffers, rewards `N`,
//!   and the done flags are kept apart: `terminated` (a true terminal state: success or failure,
//!   no bootstrap) and `truncated` (a time-out: bootstrap from the value of the final state).
//! - **Auto-reset.** An env that is done is reset inside [`VecEnv::step`]; the observation
//!   buffers then hold the *new* episode's first observation, and for truncated envs
//!   [`VecEnv::final_critic_obs`] holds the critic observation of the *true final state* (before
//!   the reset), so time-outs can be bootstrapped from it rather than from the post-reset state.
//! - **β.** Each env draws β once per episode (range and distortion from the task config) and
//!   the task places it in its actor observations; [`VecEnv::betas`] exposes the values.
//! - **Determinism.** Env `i`'s randomness comes only from `Rng::for_episode(seed, i, episode)`,
//!   so trajectories are bit-identical whatever the thread count (tested at 1 and 2 threads).

use super::rng::Rng;
use rayon::prelude::*;

/// Which observation groups to compute (the student's depth image is expensive).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Groups {
    /// Teacher-actor observations (privileged scan, noisy).
    pub actor: bool,
    /// Critic observations (privileged, noise-free, no β).
    pub critic: bool,
    /// Student observations (depth, noisy).
    pub student: bool,
}

impl Groups {
    /// Teacher training: actor and critic.
    pub const TEACHER: Groups = Groups { actor: true, critic: true, student: false };
    /// Distillation: teacher actor (for labels) and student.
    pub const DISTILL: Groups = Groups { actor: true, critic: false, student: true };
    /// Student deployment / evaluation.
    pub const STUDENT: Groups = Groups { actor: false, critic: false, student: true };
}

/// Sizes of a task's observation groups and action.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dims {
    /// Teacher-actor observation length.
    pub actor: usize,
    /// Critic observation length.
    pub critic: usize,
    /// Student observation length.
    pub student: usize,
    /// Raw action length.
    pub action: usize,
}

/// The outcome of one env step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepResult {
    /// Reward of the step.
    pub reward: f32,
    /// The episode reached a terminal state (success or failure).
    pub terminated: bool,
    /// The episode hit its time limit (and did not terminate).
    pub truncated: bool,
    /// The task's success criterion held when the episode ended (curriculum and metrics).
    pub success: bool,
}

/// Per-episode summary, reported when an episode ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeInfo {
    /// Env index.
    pub env: usize,
    /// Episode counter of that env.
    pub episode: u64,
    /// Undiscounted return.
    pub ret: f32,
    /// Steps taken.
    pub steps: u32,
    /// Ended by success.
    pub success: bool,
    /// Ended by a terminal state (success or failure) rather than a time-out.
    pub terminated: bool,
    /// β of the episode.
    pub beta: f32,
    /// Curriculum level the episode ran at.
    pub level: u32,
}

/// One environment the vectorised env steps: a task's state and logic (the simulated navigation
/// or pick task; which task it is, is the core's [`ramm_core::obs::Task`]).
pub trait Env: Send {
    /// Buffer sizes.
    fn dims(&self) -> Dims;
    /// Starts a new episode (scene, robot, goal, β) from `rng`.
    fn reset(&mut self, rng: &mut Rng);
    /// Starts a new episode whose *instance* (what an evaluation holds fixed across the
    /// rollouts of one environment: the room, the table) is drawn from `instance` and whose
    /// remaining draws (the robot's start) from `rollout`; the caller steps the episode with
    /// `rollout`. `reset(rng)` makes the same draws in the same order from one stream. A task
    /// without that split draws everything from `instance`.
    fn reset_split(&mut self, instance: &mut Rng, _rollout: &mut Rng) {
        self.reset(instance);
    }
    /// Advances one control step with the raw policy action.
    fn step(&mut self, action: &[f32], rng: &mut Rng) -> StepResult;
    /// Writes the requested observation groups of the current state (slices may be empty when
    /// the group is not requested).
    fn observe(
        &mut self,
        groups: Groups,
        rng: &mut Rng,
        actor: &mut [f32],
        critic: &mut [f32],
        student: &mut [f32],
    );
    /// Called once when an episode ends, before the reset (curriculum update).
    fn end_episode(&mut self, success: bool, rng: &mut Rng);
    /// β of the current episode.
    fn beta(&self) -> f32;
    /// Curriculum level of the current episode.
    fn level(&self) -> u32;
    /// Sets the env-steps training has collected so far (reward schedules).
    fn set_env_steps(&mut self, _env_steps: u64) {}
    /// The episode's time limit in control steps (0: none).
    fn episode_steps(&self) -> u32 {
        0
    }
    /// Moves the current episode's step counter to `elapsed` (< [`Env::episode_steps`]), so
    /// that it times out `elapsed` steps early; nothing else of the state changes.
    fn set_elapsed(&mut self, _elapsed: u32) {}
    /// Forces the curriculum level from the next episode on (a resumed run restores its
    /// levels).
    fn set_level(&mut self, _level: u32) {}
}

struct Slot<T> {
    task: T,
    rng: Rng,
    episode: u64,
    steps: u32,
    ret: f32,
}

impl<T: Env> Slot<T> {
    /// Starts episode `self.episode` of env `env`: its own random stream, a task reset, zeroed
    /// counters.
    fn start_episode(&mut self, seed: u64, env: usize) {
        self.rng = Rng::for_episode(seed, env as u64, self.episode);
        self.task.reset(&mut self.rng);
        self.steps = 0;
        self.ret = 0.0;
    }
}

/// N envs of task `T`.
pub struct VecEnv<T: Env> {
    slots: Vec<Slot<T>>,
    seed: u64,
    groups: Groups,
    dims: Dims,
    actor: Vec<f32>,
    critic: Vec<f32>,
    student: Vec<f32>,
    final_critic: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    finished: Vec<Option<EpisodeInfo>>,
}

impl<T: Env> std::fmt::Debug for VecEnv<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VecEnv")
            .field("n", &self.slots.len())
            .field("seed", &self.seed)
            .field("dims", &self.dims)
            .finish()
    }
}

fn group_len(on: bool, dim: usize) -> usize {
    if on { dim } else { 0 }
}

/// Buffer length for `n` envs of a group with rows of `len` (one placeholder float per env for an
/// un-requested group; see [`chunks`]).
fn buffer_len(n: usize, len: usize) -> usize {
    n * len.max(1)
}

impl<T: Env> VecEnv<T> {
    /// `tasks.len()` envs seeded from `seed`, computing `groups`; every env is reset.
    ///
    /// # Panics
    /// If `tasks` is empty or the tasks disagree on their dims.
    pub fn new(tasks: Vec<T>, seed: u64, groups: Groups) -> Self {
        assert!(!tasks.is_empty(), "a VecEnv needs at least one env");
        let dims = tasks[0].dims();
        assert!(tasks.iter().all(|t| t.dims() == dims), "all envs of a VecEnv share their dims");
        let n = tasks.len();
        let mut v = Self {
            slots: tasks
                .into_iter()
                .enumerate()
                .map(|(i, task)| Slot {
                    task,
                    rng: Rng::for_episode(seed, i as u64, 0),
                    episode: 0,
                    steps: 0,
                    ret: 0.0,
                })
                .collect(),
            seed,
            groups,
            dims,
            actor: vec![0.0; buffer_len(n, group_len(groups.actor, dims.actor))],
            critic: vec![0.0; buffer_len(n, group_len(groups.critic, dims.critic))],
            student: vec![0.0; buffer_len(n, group_len(groups.student, dims.student))],
            final_critic: vec![0.0; buffer_len(n, group_len(groups.critic, dims.critic))],
            rewards: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            finished: vec![None; n],
        };
        v.reset_all();
        v
    }

    /// Number of envs.
    pub fn len(&self) -> usize {
        self.slots.len()
    }
    /// Always false (a VecEnv has at least one env).
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }
    /// Buffer sizes.
    pub fn dims(&self) -> Dims {
        self.dims
    }
    /// The groups computed.
    pub fn groups(&self) -> Groups {
        self.groups
    }

    /// Row lengths of the actor, critic and student buffers (0 for an un-requested group).
    fn row_lens(&self) -> (usize, usize, usize) {
        let (g, d) = (self.groups, self.dims);
        (
            group_len(g.actor, d.actor),
            group_len(g.critic, d.critic),
            group_len(g.student, d.student),
        )
    }

    /// Resets every env to a fresh episode (episode counters continue).
    pub fn reset_all(&mut self) {
        let g = self.groups;
        let (la, lc, ls) = self.row_lens();
        let seed = self.seed;
        self.slots
            .par_iter_mut()
            .enumerate()
            .zip(chunks(&mut self.actor, la))
            .zip(chunks(&mut self.critic, lc))
            .zip(chunks(&mut self.student, ls))
            .for_each(|((((i, s), a), c), st)| {
                s.start_episode(seed, i);
                s.task.observe(g, &mut s.rng, a, c, st);
            });
    }

    /// Steps every env with its row of `actions` (`N × action`), auto-resetting finished ones.
    ///
    /// # Panics
    /// If `actions.len() != N × action`.
    pub fn step(&mut self, actions: &[f32]) {
        let (g, d) = (self.groups, self.dims);
        assert_eq!(actions.len(), self.slots.len() * d.action, "actions must be N × {}", d.action);
        let (la, lc, ls) = self.row_lens();
        let seed = self.seed;
        self.slots
            .par_iter_mut()
            .enumerate()
            .zip(actions.par_chunks(d.action))
            .zip(chunks(&mut self.actor, la))
            .zip(chunks(&mut self.critic, lc))
            .zip(chunks(&mut self.student, ls))
            .zip(chunks(&mut self.final_critic, lc))
            .zip(self.rewards.par_iter_mut())
            .zip(self.terminated.par_iter_mut())
            .zip(self.truncated.par_iter_mut())
            .zip(self.finished.par_iter_mut())
            .for_each(|((((((((((i, s), act), a), c), st), fc), r), term), trunc), fin)| {
                let out = s.task.step(act, &mut s.rng);
                s.steps += 1;
                s.ret += out.reward;
                *r = out.reward;
                *term = out.terminated;
                *trunc = out.truncated && !out.terminated;
                *fin = None;
                if out.terminated || out.truncated {
                    if *trunc && g.critic {
                        // The true final state, for bootstrapping the time-out.
                        s.task.observe(
                            Groups { actor: false, critic: true, student: false },
                            &mut s.rng,
                            &mut [],
                            fc,
                            &mut [],
                        );
                    }
                    *fin = Some(EpisodeInfo {
                        env: i,
                        episode: s.episode,
                        ret: s.ret,
                        steps: s.steps,
                        success: out.success,
                        terminated: out.terminated,
                        beta: s.task.beta(),
                        level: s.task.level(),
                    });
                    s.task.end_episode(out.success, &mut s.rng);
                    s.episode += 1;
                    s.start_episode(seed, i);
                }
                s.task.observe(g, &mut s.rng, a, c, st);
            });
    }

    /// Teacher-actor observations, `N × actor` (empty unless requested).
    pub fn actor_obs(&self) -> &[f32] {
        if self.groups.actor { &self.actor } else { &[] }
    }
    /// Critic observations, `N × critic` (empty unless requested).
    pub fn critic_obs(&self) -> &[f32] {
        if self.groups.critic { &self.critic } else { &[] }
    }
    /// Student observations, `N × student` (empty unless requested).
    pub fn student_obs(&self) -> &[f32] {
        if self.groups.student { &self.student } else { &[] }
    }
    /// Critic observation of the true final state of envs truncated in the last step (rows of
    /// other envs are stale).
    pub fn final_critic_obs(&self) -> &[f32] {
        if self.groups.critic { &self.final_critic } else { &[] }
    }
    /// Rewards of the last step.
    pub fn rewards(&self) -> &[f32] {
        &self.rewards
    }
    /// Terminal flags of the last step.
    pub fn terminated(&self) -> &[bool] {
        &self.terminated
    }
    /// Time-out flags of the last step (never set together with `terminated`).
    pub fn truncated(&self) -> &[bool] {
        &self.truncated
    }
    /// Terminated or truncated, per env, in the last step (the `done` of the learning maths).
    pub fn dones(&self) -> Vec<bool> {
        self.terminated.iter().zip(&self.truncated).map(|(a, b)| *a || *b).collect()
    }
    /// Episodes that ended in the last step, in env order.
    pub fn finished(&self) -> impl Iterator<Item = &EpisodeInfo> {
        self.finished.iter().flatten()
    }
    /// β of every env's current episode.
    pub fn betas(&self) -> Vec<f32> {
        self.slots.iter().map(|s| s.task.beta()).collect()
    }
    /// Curriculum level of every env's current episode.
    pub fn levels(&self) -> Vec<u32> {
        self.slots.iter().map(|s| s.task.level()).collect()
    }
    /// Sets the env-steps training has collected on every env (reward schedules).
    pub fn set_env_steps(&mut self, env_steps: u64) {
        self.slots.iter_mut().for_each(|s| s.task.set_env_steps(env_steps));
    }
    /// Spreads the current episodes uniformly over the episode phase: env `i`'s step counter
    /// jumps to a draw from `[0, time limit)`, so its first episode times out early by that
    /// much (rsl_rl's `init_at_random_ep_len`). Without it every env starts at step 0 and, in a
    /// task whose episodes mostly run to the time-out, each rollout sees the same slice of the
    /// episode in every env, and time-outs and curriculum updates come in bursts. Deterministic:
    /// the draws come from a stream of their own per env and episode.
    pub fn stagger_episodes(&mut self) {
        for (i, s) in self.slots.iter_mut().enumerate() {
            let limit = s.task.episode_steps();
            if limit > 1 {
                let mut rng = Rng::for_episode(self.seed ^ STAGGER_STREAM, i as u64, s.episode);
                s.task.set_elapsed(rng.below(limit));
            }
        }
    }
    /// Forces every env's curriculum level from its next episode on, then resets all envs so
    /// that the levels take effect now.
    pub fn restore_levels(&mut self, levels: &[u32]) {
        for (s, &l) in self.slots.iter_mut().zip(levels) {
            s.task.set_level(l);
        }
        self.reset_all();
    }
    /// The envs (read-only; for rendering and tests).
    pub fn task(&self, i: usize) -> Option<&T> {
        self.slots.get(i).map(|s| &s.task)
    }
}

/// Seed offset of [`VecEnv::stagger_episodes`]' draws.
const STAGGER_STREAM: u64 = 0x5354_4147;

/// `len`-sized mutable rows of `buf` as a parallel iterator. An un-requested group has
/// `len == 0` and a placeholder buffer of one float per env, which yields empty rows so that it
/// still zips with every env.
fn chunks(buf: &mut [f32], len: usize) -> impl IndexedParallelIterator<Item = &mut [f32]> + '_ {
    let (size, keep) = if len == 0 { (1, 0) } else { (len, len) };
    buf.par_chunks_mut(size).map(move |row| &mut row[..keep])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 1-D toy task: the state walks by the action plus noise; success at |x| > 1, time-out at 5.
    struct Walk {
        x: f32,
        t: u32,
        beta: f32,
        level: u32,
    }

    impl Env for Walk {
        fn dims(&self) -> Dims {
            Dims { actor: 2, critic: 1, student: 3, action: 1 }
        }
        fn reset(&mut self, rng: &mut Rng) {
            self.x = rng.symmetric(0.1);
            self.t = 0;
            self.beta = rng.symmetric(1.0);
        }
        fn step(&mut self, a: &[f32], rng: &mut Rng) -> StepResult {
            self.x += a[0] + rng.symmetric(0.05);
            self.t += 1;
            let success = self.x.abs() > 1.0;
            StepResult { reward: self.x, terminated: success, truncated: self.t >= 5, success }
        }
        fn episode_steps(&self) -> u32 {
            5
        }
        fn set_elapsed(&mut self, elapsed: u32) {
            self.t = elapsed;
        }
        fn observe(
            &mut self,
            g: Groups,
            rng: &mut Rng,
            a: &mut [f32],
            c: &mut [f32],
            s: &mut [f32],
        ) {
            if g.actor {
                a.copy_from_slice(&[self.x + rng.symmetric(0.01), self.beta]);
            }
            if g.critic {
                c[0] = self.x;
            }
            if g.student {
                s.copy_from_slice(&[self.x, self.t as f32, self.beta]);
            }
        }
        fn end_episode(&mut self, success: bool, _: &mut Rng) {
            self.level = if success { self.level + 1 } else { self.level.saturating_sub(1) };
        }
        fn beta(&self) -> f32 {
            self.beta
        }
        fn level(&self) -> u32 {
            self.level
        }
    }

    fn walks(n: usize) -> Vec<Walk> {
        (0..n).map(|_| Walk { x: 0.0, t: 0, beta: 0.0, level: 0 }).collect()
    }

    fn rollout(threads: usize, groups: Groups) -> Vec<u32> {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut v = VecEnv::new(walks(37), 5, groups);
            let mut trace = Vec::new();
            for k in 0..40 {
                let actions: Vec<f32> = (0..37).map(|i| ((i + k) % 5) as f32 * 0.1 - 0.2).collect();
                v.step(&actions);
                trace.extend(
                    v.actor_obs()
                        .iter()
                        .chain(v.critic_obs())
                        .chain(v.rewards())
                        .map(|x| x.to_bits()),
                );
                trace.extend(
                    v.terminated()
                        .iter()
                        .zip(v.truncated())
                        .map(|(&a, &b)| u32::from(a) | (u32::from(b) << 1)),
                );
            }
            trace
        })
    }

    #[test]
    fn same_seed_same_bits_at_one_and_two_threads() {
        assert_eq!(rollout(1, Groups::TEACHER), rollout(2, Groups::TEACHER));
    }

    #[test]
    fn terminated_and_truncated_are_kept_apart_with_the_true_final_obs() {
        let mut v = VecEnv::new(walks(4), 1, Groups::TEACHER);
        let mut saw_trunc = false;
        for _ in 0..5 {
            let before: Vec<f32> = v.critic_obs().to_vec();
            v.step(&[0.01, 0.01, 0.01, 0.01]);
            for (i, prev) in before.iter().enumerate() {
                assert!(!(v.terminated()[i] && v.truncated()[i]));
                if v.truncated()[i] {
                    saw_trunc = true;
                    // The final obs is the pre-reset state: near the last obs plus one small step,
                    // while the fresh episode restarts near 0.
                    let fin = v.final_critic_obs()[i];
                    assert!((fin - prev).abs() < 0.1, "final {fin} vs previous {prev}");
                    assert!(v.critic_obs()[i].abs() <= 0.1, "post-reset obs is a new episode");
                }
            }
        }
        assert!(saw_trunc);
        let infos: Vec<_> = v.finished().collect();
        assert_eq!(infos.len(), 4);
        assert!(infos.iter().all(|e| e.steps == 5 && !e.terminated));
    }

    #[test]
    fn unrequested_groups_are_empty() {
        let v = VecEnv::new(walks(3), 1, Groups::STUDENT);
        assert!(v.actor_obs().is_empty() && v.critic_obs().is_empty());
        assert_eq!(v.student_obs().len(), 9);
    }

    /// The phase of a fresh VecEnv: every env at step 0 (all time out together) unless
    /// staggered; staggered, the first time-outs spread over the whole limit, flat within a
    /// bound, and the same seed staggers the same way.
    #[test]
    fn staggered_episodes_time_out_spread_over_the_limit() {
        let first_timeouts = |stagger: bool| {
            let n = 2000;
            let mut v = VecEnv::new(walks(n), 9, Groups::TEACHER);
            if stagger {
                v.stagger_episodes();
            }
            let mut at = vec![0usize; 5];
            let mut seen = vec![false; n];
            for count in &mut at {
                // Zero action and tiny noise: no env reaches |x| > 1, all run to the time-out.
                v.step(&vec![0.0; n]);
                for (i, &t) in v.truncated().iter().enumerate() {
                    if t && !seen[i] {
                        seen[i] = true;
                        *count += 1;
                    }
                }
            }
            at
        };
        assert_eq!(first_timeouts(false), vec![0, 0, 0, 0, 2000], "lock-step without it");
        let at = first_timeouts(true);
        assert_eq!(at.iter().sum::<usize>(), 2000);
        // Uniform over 5 phases: 400 each, ±5 σ (σ = √(2000·0.2·0.8) ≈ 18).
        assert!(at.iter().all(|&c| (310..=490).contains(&c)), "{at:?}");
        assert_eq!(at, first_timeouts(true), "deterministic");
    }

    #[test]
    fn betas_are_drawn_per_episode() {
        let mut v = VecEnv::new(walks(8), 2, Groups::TEACHER);
        let first = v.betas();
        assert!(first.windows(2).any(|w| w[0] != w[1]), "β differs across envs");
        for _ in 0..5 {
            v.step(&[0.0; 8]);
        }
        assert_ne!(first, v.betas(), "β redrawn at the reset");
    }
}
