//! The level curriculum: per-env levels that rise on success and fall on failure.
//!
//! The paper's rule: 10 levels (navigation) or 20 (pick), tracked per environment; +1 on success
//! (capped at the top), −1 on failure or termination (floored at 0); an env at the top level
//! samples its next level uniformly from all levels, so the policy keeps seeing easy cases.

use super::rng::Rng;

/// One env's curriculum state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Curriculum {
    levels: u32,
    level: u32,
    /// The env has reached the top level at least once (from then on levels are sampled).
    at_top: bool,
}

impl Curriculum {
    /// Starts at level 0 of `levels` (≥ 1).
    pub fn new(levels: u32) -> Self {
        Self { levels: levels.max(1), level: 0, at_top: false }
    }
    /// The current level.
    pub fn level(&self) -> u32 {
        self.level
    }
    /// The number of levels.
    pub fn levels(&self) -> u32 {
        self.levels
    }
    /// Whether the env has reached the top level.
    pub fn reached_top(&self) -> bool {
        self.at_top
    }
    /// Updates the level after an episode; `success` is the task's success criterion.
    pub fn update(&mut self, success: bool, rng: &mut Rng) {
        let top = self.levels - 1;
        if self.at_top {
            // Once the top was reached, the next level is sampled uniformly whatever the outcome.
            self.level = rng.below(self.levels);
            return;
        }
        if success {
            self.level = (self.level + 1).min(top);
            if self.level == top {
                self.at_top = true;
            }
        } else {
            self.level = self.level.saturating_sub(1);
        }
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
        assert!(c.reached_top());
    }

    #[test]
    fn the_top_level_samples_uniformly() {
        let mut rng = Rng::for_episode(1, 0, 0);
        let mut c = Curriculum::new(10);
        for _ in 0..9 {
            c.update(true, &mut rng);
        }
        let mut seen = [0u32; 10];
        for i in 0..10_000 {
            c.update(i % 2 == 0, &mut rng);
            seen[c.level() as usize] += 1;
        }
        assert!(seen.iter().all(|&n| (800..1200).contains(&n)), "{seen:?}");
    }
}
