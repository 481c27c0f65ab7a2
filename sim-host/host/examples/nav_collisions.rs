//! Where navigation teachers collide: plays rollout 0 of each of the first `N` instances of the
//! evaluation protocol's seed `SEED` (top level, the reward of the policy's manifest) at one β,
//! and classifies every collision — the task's own [`Contact`](ramm_sim::env::nav::Contact) —
//! by the link that hit (base or arm), what it hit (static obstacle or wall, the moving
//! cylinder, or for an arm link the floor), how the base was moving just before (forward,
//! backwards or sideways: the larger body velocity component) and where the thing it hit stands
//! (its centre behind the height-scan grid's first row, `x < 0` in the base frame, or not).
//!
//! ```text
//! cargo run --release -p ramm-host --example nav_collisions -- TEACHER.rmw SEED N BETA
//! VERBOSE=1 ...     # also one line per collision
//! ```
use ramm_core::obs::Role;
use ramm_host::eval::play;
use ramm_host::hal_sim::rollout_streams;
use ramm_host::policy_file::PolicyFile;
use ramm_sim::env::config::NavConfig;
use ramm_sim::env::nav::NavTask;
use ramm_sim::env::vec_env::Env;
use ramm_sim::geometry::Tag;
use std::collections::BTreeMap;
use std::sync::Arc;

fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let policy = PolicyFile::load("t", std::path::Path::new(&a[1]))?;
    let seed: u64 = a[2].parse()?;
    let n: u64 = a[3].parse()?;
    let beta: f32 = a[4].parse()?;
    assert_eq!(policy.role(), Role::Teacher);
    let cfg = Arc::new(ramm_host::eval::nav_config_at(
        &NavConfig::default(),
        policy.reward_env_steps.unwrap_or(u64::MAX),
    ));
    let blob = policy.blob();
    let mut counts: BTreeMap<String, u32> = BTreeMap::new();
    for i in 0..n {
        let mut task = NavTask::new(cfg.clone());
        task.set_level(9);
        let (mut inst, mut rng) = rollout_streams(seed, i, 0);
        task.reset_split(&mut inst, &mut rng);
        task.set_beta(beta);
        let mut tw: Vec<[f32; 3]> = Vec::new();
        play(
            &mut task,
            policy.spec,
            &blob,
            &mut rng,
            |t| &t.terms().0,
            |t| tw.push(*t.robot().base.twist()),
        )?;
        let o = task.outcome();
        let mut key = format!("{o:?}");
        if let Some(c) = task.contact() {
            let base = task.robot().base.world_pose().inverse();
            let t = tw.last().copied().unwrap_or([0.0; 3]);
            let motion = if t[1].abs() > t[0].abs() {
                "sideways"
            } else if t[0] < 0.0 {
                "backwards"
            } else {
                "forward"
            };
            let what = match c.tag {
                Tag::MovingCylinder => "cylinder",
                Tag::Floor => "floor",
                _ => "static",
            };
            // Where the thing hit stands in the base frame (the floor has no centre).
            let q = c.centre.map(|p| base.transform_point(p));
            key = match (c.link, q) {
                (0, Some(q)) => {
                    let sector = if q.x < 0.0 { "behind the grid" } else { "level with the grid" };
                    format!("base, {what}, moving {motion}, {sector}")
                }
                _ => format!("arm, {what}"),
            };
            if std::env::var_os("VERBOSE").is_some() {
                let (x, y) = q.map_or((f32::NAN, f32::NAN), |q| (q.x, q.y));
                let bearing = y.atan2(x).to_degrees();
                println!(
                    "instance {i}: {key}; {:?} at ({x:.2}, {y:.2}) m, bearing {bearing:.0}°, twist ({:.2}, {:.2}, {:.2})",
                    c.tag, t[0], t[1], t[2]
                );
            }
        }
        *counts.entry(key).or_default() += 1;
    }
    for (k, v) in counts {
        println!("{v:5}  {k}");
    }
    Ok(())
}
