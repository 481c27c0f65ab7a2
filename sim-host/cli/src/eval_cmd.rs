//! `ramm eval`: the paper's evaluation protocol ([`ramm_host::eval`]) for one or more
//! policies, with a table on stdout and `summary.json`, `rollouts.csv` and figures in `--out`.

use anyhow::{Context, Result, bail};
use ramm_core::obs::{Role, Task};
use ramm_core::risk::Distortion;
use ramm_host::eval::report::{self, DifferenceReport, PolicyReport, Report};
use ramm_host::eval::{self, Configs, EVAL_SEED, Protocol, TaskMetrics};
use ramm_host::input;
use ramm_host::policy_file::PolicyFile;
use ramm_sim::env::config::NavConfig;
use ramm_sim::env::pick::config::PickConfig;
use std::path::PathBuf;

/// The paper's β grids.
const WANG_GRID: [f32; 5] = [-1.0, -0.5, 0.0, 0.5, 1.0];
const CVAR_GRID: [f32; 5] = [0.05, 0.15, 0.25, 0.5, 1.0];

/// Arguments of `ramm figure`.
#[derive(Debug, clap::Args)]
pub struct FigureArgs {
    /// A recorded summary as `label=path/to/summary.json` (written by `ramm eval`); repeat for
    /// more, all of one task.
    #[arg(long = "summary", required = true)]
    summaries: Vec<String>,
    /// The PNG to write.
    #[arg(long)]
    out: PathBuf,
}

/// `ramm figure`: success, failure rate and CVaR-20 of return against β from summaries.
///
/// # Errors
/// A malformed `label=path`, an unreadable summary, summaries of two tasks, or I/O.
pub fn figure(a: &FigureArgs) -> Result<()> {
    let mut summaries = Vec::new();
    for s in &a.summaries {
        let (label, path) =
            s.split_once('=').with_context(|| format!("--summary {s:?}: not label=path"))?;
        summaries.push((label.to_string(), report::read_json(std::path::Path::new(path))?));
    }
    report::risk_figure(&a.out, &summaries)?;
    println!("wrote {}", a.out.display());
    Ok(())
}

/// Arguments of `ramm eval`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Task.
    #[arg(long, value_parser = crate::task_parser(), default_value = "nav")]
    task: Task,
    /// A policy as `label=path/to/blob.rmw` (its manifest `.json` beside it); repeat for more.
    #[arg(long = "policy", required = true)]
    policies: Vec<String>,
    /// β values (default: the paper's grid for the policies' distortion: Wang
    /// −1,−0.5,0,0.5,1; CVaR 0.05,0.15,0.25,0.5,1).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, value_parser = crate::finite_beta)]
    betas: Option<Vec<f32>>,
    /// Instances (navigation rooms, pick tables): the strata.
    #[arg(long, default_value_t = 32)]
    instances: u32,
    /// Rollouts per instance.
    #[arg(long, default_value_t = 25)]
    rollouts: u32,
    /// Pick: the hard instance, played `--rollouts` times (default 800).
    #[arg(long)]
    hard: bool,
    /// Seed of instances and rollouts (held out from training).
    #[arg(long, default_value_t = EVAL_SEED)]
    seed: u64,
    /// Curriculum level (default: the top one, as in the paper's protocol).
    #[arg(long)]
    level: Option<u32>,
    /// Bootstrap replicates per interval.
    #[arg(long, default_value_t = 2000)]
    reps: usize,
    /// Teacher–student pairs for the per-term differences, as `teacher:student` labels
    /// (default: the one pair when exactly one teacher and one student are evaluated).
    #[arg(long = "pair")]
    pairs: Vec<String>,
    /// Task config (TOML); defaults to the paper's settings.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Score every policy with the reward its task's schedule has reached at this many training
    /// env-steps, instead of the point its manifest records (`provenance.reward_env_steps`; a
    /// manifest without one needs this flag).
    #[arg(long)]
    reward_env_steps: Option<u64>,
    /// Output directory.
    #[arg(long, default_value = "runs/eval")]
    out: PathBuf,
    /// Copy the summary to this repository path and write every policy's headline results
    /// (success and collision rate per β) into its manifest's `evaluation`, pointing there
    /// (needs the five-point grid).
    #[arg(long)]
    record: Option<PathBuf>,
    /// Write into an `--out` directory that already holds files (they are replaced; files of an
    /// earlier evaluation that this one does not write stay), and let `--record` replace a
    /// manifest's evaluation with one of fewer episodes.
    #[arg(long)]
    force: bool,
}

/// Most bootstrap replicates and rollouts per β an evaluation may ask for (the paper's protocol
/// is 2 000 replicates of 800 rollouts; these bounds keep a typo from asking for gigabytes).
const MAX_REPS: usize = 100_000;
const MAX_ROLLOUTS: u64 = 1_000_000;

fn config_name(a: &Args) -> String {
    a.config.as_ref().map_or_else(String::new, |p| p.display().to_string())
}

/// Runs `ramm eval`.
pub fn main(a: &Args) -> Result<()> {
    if !(1..=MAX_REPS).contains(&a.reps) {
        bail!("--reps {} must be in 1..={MAX_REPS}", a.reps);
    }
    let per_beta = u64::from(a.instances) * u64::from(a.rollouts);
    if a.instances == 0 || a.rollouts == 0 || per_beta > MAX_ROLLOUTS {
        bail!(
            "--instances {} × --rollouts {} must be between 1 and {MAX_ROLLOUTS} rollouts per β",
            a.instances,
            a.rollouts
        );
    }
    let task = a.task;
    // The task config first: a bad one is refused before any policy file is read.
    let text = match &a.config {
        Some(p) => Some(input::read_to_string(p, input::Kind::Config)?),
        None => None,
    };
    let nav = match (&text, task) {
        (Some(t), Task::Navigation) => NavConfig::from_toml(t).with_context(|| config_name(a))?,
        _ => NavConfig::default(),
    };
    let pick = match (&text, task) {
        (Some(t), Task::Pick) => PickConfig::from_toml(t).with_context(|| config_name(a))?,
        _ => PickConfig::default(),
    };
    let mut policies = Vec::new();
    for p in &a.policies {
        let (label, path) = match p.split_once('=') {
            Some((l, path)) => (l.to_string(), PathBuf::from(path)),
            None => {
                let path = PathBuf::from(p);
                let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
                (stem.unwrap_or_else(|| p.clone()), path)
            }
        };
        policies.push(PolicyFile::load(&label, &path)?);
    }
    let betas = match &a.betas {
        Some(b) => b.clone(),
        None => default_grid(&policies)?,
    };
    let pick = if a.hard { eval::hard_pick_config(&pick) } else { pick };
    let (instances, rollouts) = if a.hard {
        if task != Task::Pick {
            bail!("--hard is the pick task's hard instance");
        }
        (1, if a.rollouts == 25 { 800 } else { a.rollouts })
    } else {
        (a.instances, a.rollouts)
    };
    let levels = ramm_sim::env::levels(task, &nav, &pick);
    let level = a.level.unwrap_or(levels - 1);
    if level >= levels {
        bail!("--level {level} is beyond the {levels} curriculum levels");
    }
    let points = policies
        .iter()
        .map(|p| {
            a.reward_env_steps.or(p.reward_env_steps).with_context(|| {
                format!(
                    "{}: its manifest records no provenance.reward_env_steps (the reward it was \
                     trained on); pass --reward-env-steps",
                    p.path
                )
            })
        })
        .collect::<Result<Vec<u64>>>()?;
    let protocol = Protocol { task, instances, rollouts, seed: a.seed, level, hard: a.hard };
    // Everything that can be refused is refused before the rollouts.
    let pairs = pairs(a, &policies)?;
    for &(t, s) in &pairs {
        if points[t] != points[s] {
            bail!(
                "{} and {} were trained on rewards of different schedule points ({} and {} \
                 env-steps): their term differences would compare two rewards; pass \
                 --reward-env-steps",
                policies[t].label,
                policies[s].label,
                points[t],
                points[s]
            );
        }
    }
    if let Some(dest) = &a.record {
        if betas.len() != 5 {
            bail!("--record needs the five-point β grid, not {} β", betas.len());
        }
        if dest.is_absolute() || dest.components().any(|c| c == std::path::Component::ParentDir) {
            bail!(
                "--record {}: the manifest records this path, so it must be relative and inside \
                 the repository (e.g. weights/eval/<name>.json)",
                dest.display()
            );
        }
        // A manifest's headline results are not replaced by a smaller evaluation.
        let episodes = instances * rollouts;
        for p in &policies {
            if let Some(had) = p.recorded_episodes.filter(|&had| had > episodes && !a.force) {
                bail!(
                    "--record: {} holds an evaluation of {had} episodes per β; this one has \
                     {episodes} (pass --force to replace it)",
                    PathBuf::from(&p.path).with_extension("json").display()
                );
            }
        }
    }
    if !a.force && std::fs::read_dir(&a.out).is_ok_and(|mut d| d.next().is_some()) {
        bail!(
            "--out {} already holds files (an earlier evaluation?); choose another directory or \
             pass --force",
            a.out.display()
        );
    }
    std::fs::create_dir_all(&a.out).with_context(|| a.out.display().to_string())?;
    eprintln!(
        "ramm eval: {task:?}, {instances} instances × {rollouts} rollouts per β at level {level}, β {betas:?}"
    );
    let mut csv = String::new();
    let mut reports = Vec::new();
    let mut played = Vec::new();
    for (p, &at) in policies.iter().zip(&points) {
        let configs = Configs::at(&nav, &pick, at);
        let mut results = Vec::new();
        let mut per_beta = Vec::new();
        let mut cache: Vec<(f32, Vec<eval::Rollout>)> = Vec::new();
        for &beta in &betas {
            let applied = p.applied_beta(beta);
            let t0 = std::time::Instant::now();
            let rs = match cache.iter().find(|(b, _)| b.to_bits() == applied.to_bits()) {
                Some((_, rs)) => rs.clone(),
                None => {
                    let rs = eval::rollouts(p, &protocol, &configs, beta)?;
                    cache.push((applied, rs.clone()));
                    rs
                }
            };
            let r = report::summarise(task, &rs, beta, applied, a.reps, a.seed);
            eprintln!(
                "  {:<20} β {beta:>5.2} (runs at {applied:.2}): {} rollouts in {:.1} s",
                p.label,
                rs.len(),
                t0.elapsed().as_secs_f64()
            );
            report::csv_rows(&mut csv, task, &p.label, beta, &rs);
            results.push(r);
            per_beta.push((beta, rs));
        }
        reports.push(PolicyReport::new(p, at, results));
        played.push(per_beta);
    }
    let mut differences = Vec::new();
    for (t, s) in pairs {
        let by_beta = played[t]
            .iter()
            .zip(&played[s])
            .map(|((b, rt), (_, rs))| {
                report::term_differences(task, rt, rs, a.reps, a.seed).map(|d| (*b, d))
            })
            .collect::<Result<_>>()?;
        differences.push(DifferenceReport {
            teacher: policies[t].label.clone(),
            student: policies[s].label.clone(),
            by_beta,
        });
    }
    let report = Report {
        protocol,
        bootstrap_reps: a.reps,
        confidence: report::CONFIDENCE,
        policies: reports,
        differences,
    };
    println!("{}", report::table(&report));
    let summary = a.out.join("summary.json");
    report::write_json(&summary, &report)?;
    let rows = a.out.join("rollouts.csv");
    ramm_host::atomic::write(&rows, csv)?;
    let figures = report::figures(&a.out, &report)?;
    println!("wrote {}, {}", summary.display(), rows.display());
    for f in figures {
        println!("wrote {}", f.display());
    }
    if let Some(dest) = &a.record {
        if let Some(d) = dest.parent() {
            std::fs::create_dir_all(d)?;
        }
        std::fs::copy(&summary, dest).with_context(|| dest.display().to_string())?;
        for (p, r) in policies.iter().zip(&report.policies) {
            let m = record(p, r, task, dest)?;
            println!("recorded the evaluation in {}", m.display());
        }
    }
    Ok(())
}

/// Writes `r`'s headline results into `p`'s manifest; returns the manifest's path.
fn record(
    p: &PolicyFile,
    r: &PolicyReport,
    task: Task,
    summary: &std::path::Path,
) -> Result<PathBuf> {
    use ramm_core::weights::Evaluation;
    let five = |f: &dyn Fn(&report::BetaResult) -> f64| -> Result<[f32; 5]> {
        let v: Vec<f32> = r.results.iter().map(|b| f(b) as f32).collect();
        v.try_into().map_err(|_| anyhow::anyhow!("--record needs a grid of five β"))
    };
    let collision = |b: &report::BetaResult| b.metrics[task.failure_name()].mean.point;
    let path = PathBuf::from(&p.path).with_extension("json");
    let text = input::read(&path, input::Kind::Manifest)?;
    let mut m = input::parse_manifest(&text).with_context(|| path.display().to_string())?;
    let summary = summary.display().to_string();
    m.evaluation = Some(Evaluation {
        summary: &summary,
        episodes: r.results.first().map_or(0, |b| b.n as u32),
        betas: five(&|b| f64::from(b.beta))?,
        success: five(&|b| b.metrics["success"].mean.point)?,
        collision: five(&collision)?,
    });
    let mut buf = vec![0u8; 4096];
    let n = m.write(&mut buf).with_context(|| path.display().to_string())?;
    ramm_host::atomic::write(&path, &buf[..n])?;
    Ok(path)
}

/// The paper's grid for the policies' distortion (policies trained at one β do not choose).
fn default_grid(policies: &[PolicyFile]) -> Result<Vec<f32>> {
    let mut kinds = policies
        .iter()
        .filter(|p| p.risk.beta_min < p.risk.beta_max)
        .map(|p| p.risk.distortion)
        .collect::<Vec<_>>();
    kinds.dedup();
    match kinds.as_slice() {
        [] | [Distortion::Wang] | [Distortion::Neutral] => Ok(WANG_GRID.to_vec()),
        [Distortion::Cvar] => Ok(CVAR_GRID.to_vec()),
        _ => bail!(
            "the policies were trained with different distortions, whose β mean different \
             things: evaluate them separately or pass --betas"
        ),
    }
}

/// Indices of the (teacher, student) pairs.
fn pairs(a: &Args, policies: &[PolicyFile]) -> Result<Vec<(usize, usize)>> {
    let find = |label: &str| {
        policies.iter().position(|p| p.label == label).with_context(|| format!("no policy {label}"))
    };
    if a.pairs.is_empty() {
        let t: Vec<usize> =
            (0..policies.len()).filter(|&i| policies[i].role() == Role::Teacher).collect();
        let s: Vec<usize> =
            (0..policies.len()).filter(|&i| policies[i].role() == Role::Student).collect();
        return Ok(if t.len() == 1 && s.len() == 1 { vec![(t[0], s[0])] } else { Vec::new() });
    }
    a.pairs
        .iter()
        .map(|p| {
            let (t, s) =
                p.split_once(':').with_context(|| format!("--pair {p}: teacher:student"))?;
            Ok((find(t)?, find(s)?))
        })
        .collect()
}
