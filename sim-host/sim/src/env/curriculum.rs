//! The level curriculum: per-env levels that rise on success and fall on failure.
//!
//! The paper's rule (its curriculum table): 10 levels (navigation) or 20 (pick), tracked per
//! environment; success: +1, capped at the top, and "at max sample levels uniformly"; failure or
//! termination: −1, floored at 0. Read as legged_gym's terrain curriculum and IsaacLab's
//! `terrain_levels_vel` do it: only an env that **succeeds at the top** has its next level drawn
//! uniformly from all levels; every other episode moves its env by ±1, at the top included (a
//! failure at the top steps down one level). An env that was sent down by the draw climbs back by
//! successes, so most of a trained policy's episodes run at or near the top, and easy levels keep
//! being seen.
//!
//! The state is the level alone: [`Curriculum::at_level`] restores it exactly (a resumed run).

use super::rng::Rng;

/// One env's curriculum state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Curriculum {
    levels: u32,
    level: u32,
}

impl Curriculum {
    /// Starts at level 0 of `levels` (≥ 1).
    pub fn new(levels: u32) -> Self {
        Self::at_level(levels, 0)
    }
    /// At `level` (clamped to the top) of `levels` (≥ 1).
    pub fn at_level(levels: u32, level: u32) -> Self {
        let levels = levels.max(1);
        Self { levels, level: level.min(levels - 1) }
    }
    /// The current level.
    pub fn level(&self) -> u32 {
        self.level
    }
    /// The number of levels.
    pub fn levels(&self) -> u32 {
        self.levels
    }
    /// Whether the env is at the top level.
    pub fn at_top(&self) -> bool {
        self.level == self.levels - 1
    }
    /// Updates the level after an episode; `success` is the task's curriculum criterion.
    pub fn update(&mut self, success: bool, rng: &mut Rng) {
        self.level = match (success, self.at_top()) {
            (true, true) => rng.below(self.levels),
            (true, false) => self.level + 1,
            (false, _) => self.level.saturating_sub(1),
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_rise_fall_and_saturate() {
        let mut rng = Rng::for_episode(0, 0, 0);
        let mut c = Curriculum::new(10);
        c.update(false, &mut rng);
        assert_eq!(c.level(), 0, "floored at 0");
        for k in 1..=5 {
            c.update(true, &mut rng);
            assert_eq!(c.level(), k);
        }
        c.update(false, &mut rng);
        assert_eq!(c.level(), 4);
        for _ in 0..5 {
            c.update(true, &mut rng);
        }
        assert_eq!(c.level(), 9);
        assert!(c.at_top());
    }

    #[test]
    fn only_success_at_the_top_redraws_the_level() {
        let mut rng = Rng::for_episode(1, 0, 0);
        let mut c = Curriculum::at_level(10, 9);
        c.update(false, &mut rng);
        assert_eq!(c.level(), 8, "a failure at the top steps down one level");
        c.update(true, &mut rng);
        assert!(c.at_top());
        let mut seen = [0u32; 10];
        for _ in 0..10_000 {
            let mut d = Curriculum::at_level(10, 9);
            d.update(true, &mut rng);
            seen[d.level() as usize] += 1;
        }
        assert!(seen.iter().all(|&n| (800..1200).contains(&n)), "uniform draw: {seen:?}");
    }

    /// The regression of the old rule (every episode of an env that had once reached the top was
    /// redrawn uniformly, so its mean level pinned at the middle, 4.5 of 0–9, and 10 % of its
    /// episodes ran at the top, whatever the policy did): under the new rule a policy that
    /// succeeds 90 % of the time climbs back after each redraw, for a mean level of 5.9 and 16 %
    /// of episodes at the top (the stationary values of this chain, simulated separately).
    #[test]
    fn a_good_policy_trains_mostly_near_the_top() {
        let mut rng = Rng::for_episode(2, 0, 0);
        let mut c = Curriculum::at_level(10, 9);
        let (mut top, mut sum, n) = (0u32, 0u64, 20_000u32);
        for _ in 0..n {
            let success = rng.uniform() < 0.9;
            c.update(success, &mut rng);
            top += u32::from(c.at_top());
            sum += u64::from(c.level());
        }
        let mean = sum as f64 / f64::from(n);
        assert!((5.6..6.2).contains(&mean), "mean level {mean}");
        let at_top = f64::from(top) / f64::from(n);
        assert!((0.14..0.19).contains(&at_top), "{top} of {n} episodes at the top");
    }

    #[test]
    fn at_level_restores_the_state_exactly() {
        let mut rng = Rng::for_episode(3, 0, 0);
        let mut c = Curriculum::new(20);
        for k in 0..200 {
            c.update(k % 3 != 0, &mut rng);
            assert_eq!(Curriculum::at_level(20, c.level()), c);
        }
        assert_eq!(Curriculum::at_level(20, 99).level(), 19, "clamped to the top");
    }
}
