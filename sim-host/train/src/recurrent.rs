//! Recurrent minibatches: a rollout's env sequences split at dones into zero-padded trajectories,
//! each re-run from the hidden state stored at its first step (docs/reference/rl-spec.md §2).
//!
//! The plan is pure index arithmetic over the time-major rollout (`x[t·E + e]`), so the
//! trainer gathers every tensor with one `index_select` and the edge cases are tested here
//! without libtorch: all-done, no-done, a done at `t = 0` and at `t = T − 1`.
//!
//! Padded layout: `[L, n_traj]` time-major (`p = l · n_traj + j`), `L` the longest trajectory.

/// One trajectory: a run of steps of one env between dones.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Trajectory {
    /// Env index.
    pub env: usize,
    /// First step.
    pub start: usize,
    /// Steps.
    pub len: usize,
}

/// How to lay a minibatch of envs out as padded trajectories.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Plan {
    /// The trajectories, in env order (the order of `envs` given to [`Plan::new`]) then time.
    pub trajectories: Vec<Trajectory>,
    /// Padded length `L`.
    pub max_len: usize,
    /// Padded positions (`l · n_traj + j`) that hold real steps, in trajectory-then-time
    /// order; every other position is padding.
    pub valid: Vec<i64>,
    /// The rollout index of each entry of `valid` (same order).
    pub valid_src: Vec<i64>,
    /// For each trajectory, the rollout index of its first step (where its initial hidden state
    /// was stored).
    pub start_src: Vec<i64>,
}

impl Plan {
    /// The plan of `envs` in a rollout of `t_len` steps × `e` envs with `dones` (`T·E`, time
    /// major; a done at step `t` ends the trajectory there, and `t + 1` starts the next).
    ///
    /// # Panics
    /// If `dones.len() != t_len · e` or an env index is out of range.
    pub fn new(dones: &[bool], t_len: usize, e: usize, envs: &[usize]) -> Self {
        assert_eq!(dones.len(), t_len * e, "dones must be T × E");
        let mut trajectories = Vec::new();
        for &env in envs {
            assert!(env < e, "env {env} out of range");
            let mut start = 0;
            for t in 0..t_len {
                if dones[t * e + env] || t + 1 == t_len {
                    trajectories.push(Trajectory { env, start, len: t + 1 - start });
                    start = t + 1;
                }
            }
        }
        let n = trajectories.len();
        let max_len = trajectories.iter().map(|tr| tr.len).max().unwrap_or(0);
        let index = |tr: &Trajectory, l: usize| ((tr.start + l) * e + tr.env) as i64;
        let mut valid = Vec::with_capacity(envs.len() * t_len);
        let mut valid_src = Vec::with_capacity(envs.len() * t_len);
        for (j, tr) in trajectories.iter().enumerate() {
            for l in 0..tr.len {
                valid.push((l * n + j) as i64);
                valid_src.push(index(tr, l));
            }
        }
        let start_src = trajectories.iter().map(|tr| index(tr, 0)).collect();
        Self { trajectories, max_len, valid, valid_src, start_src }
    }

    /// Number of trajectories.
    pub fn len(&self) -> usize {
        self.trajectories.len()
    }
    /// True if the plan covers no env.
    pub fn is_empty(&self) -> bool {
        self.trajectories.is_empty()
    }
}

/// The env groups of one pass: `order` (a permutation of `0..envs`: the identity for rsl_rl's
/// fixed order, a fresh shuffle per pass otherwise) cut into `count` contiguous groups.
///
/// # Panics
/// If `order.len() != envs`.
pub fn env_groups(envs: usize, count: usize, order: Vec<usize>) -> Vec<Vec<usize>> {
    assert_eq!(order.len(), envs, "order must be a permutation of the envs");
    let count = count.clamp(1, envs.max(1));
    (0..count).map(|i| order[i * envs / count..(i + 1) * envs / count].to_vec()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every rollout index of the chosen envs appears exactly once among the valid ones, each
    /// trajectory is contiguous in time, and the padded positions of a trajectory's steps are
    /// `l · n + j` in time order.
    fn check(dones: &[bool], t: usize, e: usize, envs: &[usize]) -> Plan {
        let p = Plan::new(dones, t, e, envs);
        let mut seen = p.valid_src.clone();
        seen.sort_unstable();
        let mut want: Vec<i64> =
            envs.iter().flat_map(|&env| (0..t).map(move |s| (s * e + env) as i64)).collect();
        want.sort_unstable();
        assert_eq!(seen, want);
        let n = p.len();
        let mut k = 0;
        for (j, tr) in p.trajectories.iter().enumerate() {
            assert_eq!(p.start_src[j], (tr.start * e + tr.env) as i64);
            for l in 0..tr.len {
                assert_eq!(p.valid[k], (l * n + j) as i64, "valid entry {k}");
                assert_eq!(p.valid_src[k], ((tr.start + l) * e + tr.env) as i64);
                k += 1;
            }
            // A trajectory ends at a done or at the rollout's last step, and has no done inside.
            let last = tr.start + tr.len - 1;
            assert!(dones[last * e + tr.env] || last == t - 1);
            assert!((tr.start..last).all(|s| !dones[s * e + tr.env]));
        }
        p
    }

    #[test]
    fn no_done_is_one_trajectory_per_env() {
        let (t, e) = (5, 3);
        let p = check(&vec![false; t * e], t, e, &[2, 0]);
        assert_eq!(p.len(), 2);
        assert_eq!(p.max_len, 5);
        assert_eq!(p.trajectories[0], Trajectory { env: 2, start: 0, len: 5 });
    }

    #[test]
    fn all_done_is_one_step_trajectories() {
        let (t, e) = (4, 2);
        let p = check(&vec![true; t * e], t, e, &[0, 1]);
        assert_eq!(p.len(), 8);
        assert_eq!(p.max_len, 1);
        assert_eq!(p.valid, (0..8).collect::<Vec<i64>>());
    }

    #[test]
    fn dones_at_the_first_and_last_step() {
        let (t, e) = (6, 2);
        let mut d = vec![false; t * e];
        d[0] = true; // env 0, t = 0
        d[(t - 1) * e + 1] = true; // env 1, t = T − 1
        d[3 * e + 1] = true; // env 1, t = 3
        let p = check(&d, t, e, &[0, 1]);
        let tr: Vec<_> = p.trajectories.iter().map(|x| (x.env, x.start, x.len)).collect();
        assert_eq!(tr, vec![(0, 0, 1), (0, 1, 5), (1, 0, 4), (1, 4, 2)]);
        assert_eq!(p.max_len, 5);
        // The 1-step trajectory's second padded position is padding.
        let n = p.len();
        assert!(!p.valid.contains(&(n as i64)));
        assert_eq!(p.valid.len(), t * e);
    }

    #[test]
    fn groups_cover_every_env_once() {
        let g = env_groups(10, 3, vec![9, 8, 7, 6, 5, 4, 3, 2, 1, 0]);
        assert_eq!(g.len(), 3);
        let mut all: Vec<usize> = g.concat();
        all.sort_unstable();
        assert_eq!(all, (0..10).collect::<Vec<_>>());
        assert_eq!(g[0], vec![9, 8, 7]);
    }
}
