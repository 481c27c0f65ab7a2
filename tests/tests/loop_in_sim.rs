//! The shipped student on `ramm-core` — the code the firmware runs — closing the loop through
//! `ramm-hal`'s 30 Hz cycle, safety layer and sim backend against the simulator, in simulated
//! time on fixed seeds (the episodes of `ramm run --controller student --seed 0`).
//!
//! It runs in release builds only (`cargo test --release -p ramm-tests --test loop_in_sim`,
//! which `scripts/test.sh` does): unoptimised, the depth camera and the policy make it minutes
//! long.
//!
//! The thresholds are the evaluation's figures recorded in `docs/RESULTS.md` ("Student"), less a
//! margin for these smaller samples; the test fails if the shipped weights or the deployment
//! path lose what the evaluation measured.

use ramm_core::arch::NAV_STUDENT_CPU;
use ramm_core::weights::{Blob, Manifest};
use ramm_sim_host::env::config::NavConfig;
use ramm_sim_host::env::nav::NavOutcome;
use ramm_sim_host::hal_sim::{EpisodeId, StudentBuffers, student_episode};
use std::sync::Arc;

/// Episodes per β.
const EPISODES: u64 = 20;

fn success_rate(beta: f32) -> f64 {
    let blob = Blob::parse(ramm_weights::NAV_STUDENT_CPU).expect("the shipped blob parses");
    let m = Manifest::parse(ramm_weights::NAV_STUDENT_CPU_MANIFEST).expect("manifest");
    m.check(&blob, &NAV_STUDENT_CPU).expect("manifest matches");
    let cfg = Arc::new(NavConfig::default());
    let mut b = StudentBuffers::new(&NAV_STUDENT_CPU);
    let range = (m.risk.beta_min, m.risk.beta_max);
    let wins = (0..EPISODES)
        .filter(|&ep| {
            let id = EpisodeId::new(cfg.levels - 1, 0, ep, beta);
            let e = student_episode(&cfg, id, &blob, range, &mut b, None).expect("episode");
            e.outcome == NavOutcome::Success
        })
        .count();
    wins as f64 / EPISODES as f64
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "release only: cargo test --release -p ramm-tests --test loop_in_sim"
)]
fn the_shipped_student_reaches_the_goal_through_the_hal() {
    for beta in [-1.0, 0.0, 1.0] {
        let s = success_rate(beta);
        eprintln!("β {beta}: success {:.0} %", 100.0 * s);
        assert!(s >= MIN_SUCCESS, "β {beta}: success {s:.2} below {MIN_SUCCESS}");
    }
}

/// From `docs/RESULTS.md` ("The shipped student"): the evaluation's lowest success rate over
/// β (90 % of 100 episodes, at β = −1), less 15 points for a sample of 20 episodes.
const MIN_SUCCESS: f64 = 0.75;
