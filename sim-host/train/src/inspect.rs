//! `ramm critic`: the return distribution a trained critic predicts along an episode, under
//! several β — the paper's figure of the critic at key timesteps of a pick episode.
//!
//! The exported teacher (on `ramm-core`) plays one rollout of the evaluation protocol (the hard
//! pick instance by default) at each β; the run's critic (from its checkpoint) values the
//! privileged observation of every step. The critic is β-blind: its distributions differ
//! between β only because the β-conditioned actor goes elsewhere. At each key step — the start,
//! the first grasp, the first step at the goal (pick), a third and two thirds of the way, the
//! end — the figure draws the sorted quantiles against their fractions τ̂ᵢ = (2i+1)/(2N), and
//! the JSON gives them with V_β (the distorted value the advantage uses).

use super::ppo::risk_weights;
use super::runner::load_critic;
use anyhow::{Context, Result, bail, ensure};
use ramm_core::obs::{Role, Task as ObsTask};
use ramm_host::eval::{hard_pick_config, pick_config_at};
use ramm_host::hal_sim::rollout_streams;
use ramm_host::policy_file::{PolicyBuffers, PolicyFile};
use ramm_sim::env::pick::task::PickTask;
use ramm_sim::env::vec_env::{Env, Groups};
use ramm_sim::render::chart::{PALETTE, Panel, Point, Series, figure};
use std::path::Path;
use std::sync::Arc;
use tch::Tensor;

/// The critic's prediction at one step.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Snapshot {
    /// Control step (0 = the first observation).
    pub step: u32,
    /// Why this step: start, grasp, at_goal, third, two_thirds, end.
    pub event: &'static str,
    /// Sorted quantiles of the return.
    pub quantiles: Vec<f32>,
    /// Their mean (the risk-neutral value).
    pub mean: f32,
    /// The distorted value at the episode's β.
    pub v_beta: f32,
}

/// One episode at one β.
#[derive(Clone, Debug, serde::Serialize)]
pub struct CriticTrace {
    /// β.
    pub beta: f32,
    /// Steps played.
    pub steps: u32,
    /// Undiscounted return.
    pub ret: f64,
    /// How it ended.
    pub outcome: String,
    /// The key steps.
    pub snapshots: Vec<Snapshot>,
}

/// Plays rollout `rollout` of instance 0 of `seed` with `teacher` at each β (on the hard pick
/// instance when `hard`) and values it with the critic of the run in `run_dir`.
///
/// # Errors
/// A run that is not a pick DPPO run, or a teacher that does not match it.
pub fn critic_traces(
    run_dir: &Path,
    teacher: &PolicyFile,
    betas: &[f32],
    hard: bool,
    seed: u64,
    rollout: u64,
) -> Result<Vec<CriticTrace>> {
    let (cfg, _vs, critic) = load_critic(run_dir)?;
    ensure!(
        teacher.spec.task == ObsTask::Pick && teacher.role() == Role::Teacher,
        "{} is not a pick teacher",
        teacher.label
    );
    let Some(n) = cfg.dppo.as_ref().map(|d| d.quantiles) else {
        bail!("{}: a PPO critic predicts no distribution", run_dir.display());
    };
    let at = teacher
        .reward_env_steps
        .with_context(|| format!("{}: the manifest records no reward_env_steps", teacher.path))?;
    let pick = pick_config_at(&cfg.pick, at);
    let pick = Arc::new(if hard { hard_pick_config(&pick) } else { pick });
    let spec = teacher.spec;
    let blob = teacher.blob();
    let mut out = Vec::new();
    for &beta in betas {
        let beta = teacher.applied_beta(beta);
        let mut task = PickTask::new(pick.clone());
        task.set_level(pick.levels - 1);
        let (mut inst, mut rng) = rollout_streams(seed, 0, rollout);
        task.reset_split(&mut inst, &mut rng);
        task.set_beta(beta);
        let mut buffers = PolicyBuffers::new(spec);
        let mut net = buffers.policy(&blob).with_context(|| teacher.label.clone())?;
        let dims = task.dims();
        let (mut actor, mut crit) = (vec![0.0f32; dims.actor], vec![0.0f32; dims.critic]);
        let mut action = vec![0.0f32; dims.action];
        let mut critic_obs = Vec::new();
        let mut ret = 0.0f64;
        let g = Groups { actor: true, critic: true, student: false };
        loop {
            task.observe(g, &mut rng, &mut actor, &mut crit, &mut []);
            critic_obs.extend_from_slice(&crit);
            net.step(&actor, &mut action)?;
            let r = task.step(&action, &mut rng);
            ret += f64::from(r.reward);
            if r.terminated || r.truncated {
                break;
            }
        }
        let steps = (critic_obs.len() / dims.critic) as u32;
        let obs = Tensor::from_slice(&critic_obs).view([i64::from(steps), dims.critic as i64]);
        let b = critic.takes_beta().then(|| {
            Tensor::full([i64::from(steps)], f64::from(beta), (tch::Kind::Float, tch::Device::Cpu))
        });
        let q = tch::no_grad(|| critic.forward(&obs, b.as_ref())).sort(-1, false).0;
        let q: Vec<f32> = Vec::<f32>::try_from(q.flatten(0, -1)).context("critic output")?;
        let e = *task.episode();
        let mut keys = vec![(0, "start")];
        if let Some(s) = e.first_grasp {
            keys.push((s, "grasp"));
        }
        if let Some(s) = e.first_success {
            keys.push((s, "at_goal"));
        }
        keys.extend([(steps / 3, "third"), (2 * steps / 3, "two_thirds"), (steps - 1, "end")]);
        keys.sort_by_key(|k| k.0);
        let w = risk_weights(teacher.risk.distortion, beta, n);
        let snapshots = keys
            .into_iter()
            .map(|(step, event)| {
                let step = step.min(steps - 1);
                let quantiles = q[step as usize * n..(step as usize + 1) * n].to_vec();
                let mean = quantiles.iter().sum::<f32>() / n as f32;
                let v_beta = quantiles.iter().zip(&w).map(|(a, b)| a * b).sum();
                Snapshot { step, event, quantiles, mean, v_beta }
            })
            .collect();
        out.push(CriticTrace {
            beta,
            steps,
            ret,
            outcome: format!("{:?}", task.outcome()),
            snapshots,
        });
    }
    Ok(out)
}

/// The event's colour, the same in every panel.
fn colour(event: &str) -> [u8; 3] {
    let k = ["start", "grasp", "at_goal", "third", "two_thirds", "end"]
        .iter()
        .position(|e| *e == event)
        .unwrap_or(7);
    PALETTE[k % PALETTE.len()]
}

/// One panel per β: the quantile functions at the key steps.
///
/// # Errors
/// I/O.
pub fn write_figure(path: &Path, traces: &[CriticTrace]) -> Result<()> {
    let panels: Vec<Panel> = traces
        .iter()
        .map(|t| Panel {
            title: format!("β = {} ({}, return {:.1})", t.beta, t.outcome, t.ret),
            x_label: "quantile fraction τ".into(),
            series: t
                .snapshots
                .iter()
                .map(|s| {
                    let n = s.quantiles.len();
                    Series {
                        label: s.event.to_string(),
                        colour: colour(s.event),
                        points: s
                            .quantiles
                            .iter()
                            .enumerate()
                            .map(|(i, &v)| Point {
                                x: (2 * i + 1) as f64 / (2 * n) as f64,
                                y: f64::from(v),
                                interval: None,
                            })
                            .collect(),
                    }
                })
                .collect(),
            zero_line: true,
        })
        .collect();
    let f = std::fs::File::create(path).with_context(|| path.display().to_string())?;
    Ok(figure(&panels, panels.len().min(3)).write_png(std::io::BufWriter::new(f))?)
}
