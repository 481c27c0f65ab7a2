//! What the operator's station tells the controller at run time — β, the goal, episode start
//! and stop ([`RISK_CMD`], [`GOAL_CMD`], [`EPISODE_CMD`]) — and what the controller does when
//! the station stops telling it. No_std, no allocation.
//!
//! | input | accepted | refused or missing | counted in |
//! |---|---|---|---|
//! | β | a [`RISK_CMD`] inside the policy's β range (its manifest's) | outside it: refused, the β in force stays; none for [`OPERATOR_TIMEOUT`]: the configured `default_beta` | `risk_refused`, `risk_timeouts` |
//! | goal | a [`GOAL_CMD`] (the codec bounds it; the integer frame cannot carry a NaN) | none for [`OPERATOR_TIMEOUT`]: no goal, so no task input: the controller commands its safe stop | `goal_timeouts` |
//! | episode | [`EPISODE_CMD`] Start: the policy's memory and the episode frame are reset at the next tick; Stop: safe stop until the next Start; Reset: the latched stops of the robot and the controller are reset (see [`Session`](crate::session::Session)) and the episode ends | — | `starts`, `stops`, `resets` |
//!
//! Sequence counters and malformed frames are the [`Receiver`](crate::protocol::Receiver)'s
//! (the frames reach this type already checked). The goal is a point in the **episode frame**
//! (the odometry frame re-based at the episode's start, as [`Cycle`](crate::cycle::Cycle)
//! reports odometry); [`Operator::task_input`] turns it into the base frame the policy sees.
//!
//! [`RISK_CMD`]: crate::protocol::RISK_CMD
//! [`GOAL_CMD`]: crate::protocol::GOAL_CMD
//! [`EPISODE_CMD`]: crate::protocol::EPISODE_CMD
//! [`OPERATOR_TIMEOUT`]: crate::protocol::OPERATOR_TIMEOUT

use crate::protocol::{EpisodeAction, Message, OPERATOR_TIMEOUT};
use crate::types::{Odometry, Stamped};
use crate::units::{Duration, Instant};
use ramm_core::obs::{Task, TaskInput};

/// How the controller treats the operator's inputs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OperatorConfig {
    /// The β range of the policy (its manifest's `risk.beta_min ..= beta_max`).
    pub beta_range: (f32, f32),
    /// β while no fresh [`RISK_CMD`](crate::protocol::RISK_CMD) is in force.
    pub default_beta: f32,
    /// How long an accepted β or goal stays in force.
    pub timeout: Duration,
}

impl OperatorConfig {
    /// `beta_range` from the manifest, `default_beta` inside it, the protocol's timeout.
    ///
    /// # Errors
    /// A range that is not ordered and finite, or a default outside it.
    pub fn new(beta_range: (f32, f32), default_beta: f32) -> Result<Self, &'static str> {
        let (lo, hi) = beta_range;
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err("the beta range must be finite and ordered");
        }
        if !(lo..=hi).contains(&default_beta) {
            return Err("the default beta must lie in the beta range");
        }
        Ok(Self { beta_range, default_beta, timeout: OPERATOR_TIMEOUT })
    }
}

/// Counters of an [`Operator`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OperatorStats {
    /// β frames accepted.
    pub risk_accepted: u64,
    /// β frames refused: outside the policy's β range.
    pub risk_refused: u64,
    /// Times the operator's β lapsed and the default took over.
    pub risk_timeouts: u64,
    /// Goal frames accepted.
    pub goals: u64,
    /// Times the goal lapsed.
    pub goal_timeouts: u64,
    /// Episode starts.
    pub starts: u64,
    /// Episode stops.
    pub stops: u64,
    /// Operator resets taken.
    pub resets: u64,
}

/// The operator's inputs as the controller holds them.
#[derive(Clone, Copy, Debug)]
pub struct Operator {
    cfg: OperatorConfig,
    beta: Option<Stamped<f32>>,
    goal: Option<Stamped<[f32; 3]>>,
    running: bool,
    start_pending: bool,
    reset_pending: bool,
    stats: OperatorStats,
}

impl Operator {
    /// No β, goal or episode yet.
    pub const fn new(cfg: OperatorConfig) -> Self {
        Self {
            cfg,
            beta: None,
            goal: None,
            running: false,
            start_pending: false,
            reset_pending: false,
            stats: OperatorStats {
                risk_accepted: 0,
                risk_refused: 0,
                risk_timeouts: 0,
                goals: 0,
                goal_timeouts: 0,
                starts: 0,
                stops: 0,
                resets: 0,
            },
        }
    }

    /// Counters.
    pub const fn stats(&self) -> &OperatorStats {
        &self.stats
    }

    /// Takes a message received at `now` (already accepted by the receiver); returns whether it
    /// was one of the operator's.
    pub fn on_message(&mut self, now: Instant, message: &Message) -> bool {
        match *message {
            Message::RiskCmd { beta } => {
                let (lo, hi) = self.cfg.beta_range;
                if (lo..=hi).contains(&beta) {
                    self.stats.risk_accepted += 1;
                    self.beta = Some(Stamped::new(now, beta));
                } else {
                    self.stats.risk_refused += 1;
                }
            }
            Message::GoalCmd { x, y, z } => {
                self.stats.goals += 1;
                self.goal = Some(Stamped::new(now, [x.0, y.0, z.0]));
            }
            Message::EpisodeCmd { action: EpisodeAction::Start } => {
                self.stats.starts += 1;
                self.running = true;
                self.start_pending = true;
            }
            Message::EpisodeCmd { action: EpisodeAction::Stop } => {
                self.stats.stops += 1;
                self.running = false;
                self.start_pending = false;
            }
            Message::EpisodeCmd { action: EpisodeAction::Reset } => {
                // The episode ends too: after a reset nothing moves before the next Start.
                self.stats.resets += 1;
                self.reset_pending = true;
                self.running = false;
                self.start_pending = false;
            }
            _ => return false,
        }
        true
    }

    fn fresh<T: Copy>(&self, now: Instant, v: Option<Stamped<T>>) -> Option<T> {
        v.filter(|s| now.saturating_since(s.stamp) <= self.cfg.timeout).map(|s| s.value)
    }

    /// β for the tick at `now`: the operator's while fresh, else the configured default (each
    /// lapse counted once).
    pub fn beta(&mut self, now: Instant) -> f32 {
        match self.fresh(now, self.beta) {
            Some(b) => b,
            None => {
                if self.beta.take().is_some() {
                    self.stats.risk_timeouts += 1;
                }
                self.cfg.default_beta
            }
        }
    }

    /// The goal in the episode frame while fresh (each lapse counted once).
    pub fn goal(&mut self, now: Instant) -> Option<[f32; 3]> {
        let g = self.fresh(now, self.goal);
        if g.is_none() && self.goal.take().is_some() {
            self.stats.goal_timeouts += 1;
        }
        g
    }

    /// Whether an operator reset came since the last call ([`EpisodeAction::Reset`]; the
    /// session acts on it).
    pub fn take_reset(&mut self) -> bool {
        core::mem::take(&mut self.reset_pending)
    }

    /// Whether an episode runs (started and not stopped).
    pub const fn running(&self) -> bool {
        self.running
    }

    /// Whether a start arrived since the last call: the caller resets the policy's memory and
    /// the episode frame ([`Cycle::start_episode`](crate::cycle::Cycle::start_episode)).
    pub fn take_start(&mut self) -> bool {
        core::mem::take(&mut self.start_pending)
    }

    /// The navigation task input at `now` for the base at `odom` (its pose in the episode
    /// frame): the goal in the base frame. `None` — the controller stops — without a running
    /// episode or a fresh goal. Pick needs the perceived object beside the goal, which is not
    /// an operator input.
    pub fn task_input(&mut self, now: Instant, task: Task, odom: &Odometry) -> Option<TaskInput> {
        let goal = self.goal(now)?;
        if !self.running || task != Task::Navigation {
            return None;
        }
        let (s, c) = libm::sincosf(odom.yaw.0);
        let (dx, dy) = (goal[0] - odom.x.0, goal[1] - odom.y.0);
        Some(TaskInput::Navigation { ee_target: [c * dx + s * dy, -s * dx + c * dy, goal[2]] })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::{Metres, Radians};

    fn at(ms: u64) -> Instant {
        Instant::from_micros(ms * 1000)
    }

    fn operator() -> Operator {
        Operator::new(OperatorConfig::new((0.01, 1.0), 1.0).unwrap())
    }

    #[test]
    fn beta_outside_the_manifest_range_is_refused_and_a_lapse_falls_back_to_the_default() {
        let mut o = operator();
        assert_eq!(o.beta(at(0)), 1.0, "the default before any frame");
        assert!(o.on_message(at(10), &Message::RiskCmd { beta: 0.25 }));
        assert_eq!(o.beta(at(20)), 0.25);
        // A CVaR policy's range starts at 0.01: β = −0.5 (a Wang value) is refused.
        o.on_message(at(30), &Message::RiskCmd { beta: -0.5 });
        assert_eq!(o.beta(at(40)), 0.25, "the β in force stays");
        assert_eq!(o.beta(at(10 + 500)), 0.25, "fresh up to the timeout");
        assert_eq!(o.beta(at(10 + 501)), 1.0, "then the default");
        assert_eq!(o.beta(at(900)), 1.0);
        let s = o.stats();
        assert_eq!((s.risk_accepted, s.risk_refused, s.risk_timeouts), (1, 1, 1));
        assert!(OperatorConfig::new((0.01, 1.0), -1.0).is_err());
        assert!(OperatorConfig::new((1.0, 0.0), 0.5).is_err());
        assert!(OperatorConfig::new((f32::NAN, 1.0), 0.5).is_err());
    }

    #[test]
    fn no_task_input_without_a_started_episode_and_a_fresh_goal() {
        let mut o = operator();
        let odom = Odometry::default();
        let goal = Message::GoalCmd { x: Metres(1.0), y: Metres(0.0), z: Metres(0.8) };
        o.on_message(at(0), &goal);
        assert_eq!(o.task_input(at(10), Task::Navigation, &odom), None, "not started");
        o.on_message(at(20), &Message::EpisodeCmd { action: EpisodeAction::Start });
        assert!(o.take_start() && !o.take_start(), "a start is taken once");
        assert!(o.task_input(at(30), Task::Navigation, &odom).is_some());
        assert_eq!(o.task_input(at(501), Task::Navigation, &odom), None, "the goal lapsed");
        assert_eq!(o.stats().goal_timeouts, 1);
        o.on_message(at(600), &goal);
        assert!(o.task_input(at(610), Task::Navigation, &odom).is_some());
        o.on_message(at(620), &Message::EpisodeCmd { action: EpisodeAction::Stop });
        assert_eq!(o.task_input(at(630), Task::Navigation, &odom), None, "stopped");
        assert!(!o.on_message(
            at(640),
            &Message::GripperCmd { command: ramm_core::action::Gripper::Open }
        ));
    }

    /// The goal (2, 1, 0.5) in the episode frame, the base at (1, 1) facing +y: the goal lies
    /// 1 m to the base's right.
    #[test]
    fn the_goal_is_turned_into_the_base_frame() {
        let mut o = operator();
        o.on_message(at(0), &Message::GoalCmd { x: Metres(2.0), y: Metres(1.0), z: Metres(0.5) });
        o.on_message(at(0), &Message::EpisodeCmd { action: EpisodeAction::Start });
        let odom = Odometry {
            x: Metres(1.0),
            y: Metres(1.0),
            yaw: Radians(core::f32::consts::FRAC_PI_2),
            ..Odometry::default()
        };
        let Some(TaskInput::Navigation { ee_target }) =
            o.task_input(at(1), Task::Navigation, &odom)
        else {
            panic!("a task input");
        };
        let want = [0.0, -1.0, 0.5];
        assert!(ee_target.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-6), "{ee_target:?}");
    }
}
