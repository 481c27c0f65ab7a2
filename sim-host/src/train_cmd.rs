//! `ramm train`: train a teacher (needs the `train` feature, i.e. libtorch).

use std::path::PathBuf;

/// What every run command shares: its length, directory and output.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Override the number of iterations.
    #[arg(long)]
    iterations: Option<u32>,
    /// Stop after this many minutes of wall time (checkpoint and export at the stop).
    #[arg(long)]
    minutes: Option<f64>,
    /// Run directory (default `runs/<name>-seed<seed>`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue the run in --out from its checkpoint (its saved config is used).
    #[arg(long)]
    resume: bool,
    /// Only print errors.
    #[arg(long)]
    quiet: bool,
}

/// Arguments of `ramm train`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Task: nav or pick.
    #[arg(long, default_value = "nav")]
    task: String,
    /// Algorithm: ppo, dppo-neutral, dppo-wang or dppo-cvar.
    #[arg(long, default_value = "dppo-wang")]
    algo: String,
    /// Size profile of the networks and the run: cpu or paper.
    #[arg(long, default_value = "cpu")]
    profile: String,
    /// A TOML file whose fields replace the preset's.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override the seed.
    #[arg(long)]
    seed: Option<u64>,
    #[command(flatten)]
    run: RunArgs,
}

#[cfg(feature = "train")]
pub fn main(a: &Args) -> anyhow::Result<()> {
    use anyhow::{Context, bail};
    use ramm_sim_host::train::config::{SizeProfile, TaskKind, TrainConfig};
    use ramm_sim_host::train::runner;
    let task = match a.task.as_str() {
        "nav" => TaskKind::Nav,
        "pick" => TaskKind::Pick,
        t => bail!("unknown task {t:?}: nav or pick"),
    };
    let profile = match a.profile.as_str() {
        "cpu" => SizeProfile::Cpu,
        "paper" => SizeProfile::Paper,
        p => bail!("unknown profile {p:?}: cpu or paper"),
    };
    let (algo, distortion) = runner::parse_algo(&a.algo)?;
    let mut cfg = TrainConfig::preset(task, algo, distortion, profile);
    if let Some(p) = &a.config {
        let text = std::fs::read_to_string(p).with_context(|| p.display().to_string())?;
        cfg = cfg.overlay(&text).map_err(|e| anyhow::anyhow!("{}: {}", p.display(), e.0))?;
    }
    if let Some(n) = a.run.iterations {
        cfg.iterations = n;
    }
    if let Some(s) = a.seed {
        cfg.seed = s;
    }
    let dir = a
        .run
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/{}-seed{}", cfg.run_name(), cfg.seed)));
    if !a.run.quiet {
        eprintln!("ramm train: {} → {}", runner::describe(&cfg), dir.display());
    }
    let opts = runner::Options {
        dir,
        resume: a.run.resume,
        time_limit: a.run.minutes.map(|m| std::time::Duration::from_secs_f64(m * 60.0)),
        quiet: a.run.quiet,
    };
    let s = runner::train(cfg, &opts)?;
    if let Some(k) = s.resumed_from {
        println!("resumed from the checkpoint of iteration {k}");
    }
    if let Some(r) = s.last {
        println!(
            "iterations {}  wall {:.0} s  return {:.3}  success {:.1}%  top-level success {:.1}% ({} episodes)  level {:.2}",
            s.iterations,
            r.wall_s,
            r.mean_return,
            100.0 * r.success_rate,
            100.0 * r.top_success_rate,
            r.top_episodes,
            r.mean_level
        );
    }
    println!("teacher: {}", s.blob.display());
    Ok(())
}

#[cfg(not(feature = "train"))]
pub fn main(_: &Args) -> anyhow::Result<()> {
    anyhow::bail!(
        "this ramm was built without the `train` feature (libtorch); build it with \
         `. scripts/torch-env.sh && cargo run --release -p ramm-sim-host --features train -- train …`"
    )
}

/// Arguments of `ramm distill`.
#[derive(Debug, clap::Args)]
pub struct DistillArgs {
    /// The teacher's blob (`<run>/nav-teacher-cpu.rmw`; its manifest `.json` beside it).
    #[arg(long)]
    teacher: PathBuf,
    /// Task: nav or pick (must match the teacher).
    #[arg(long, default_value = "nav")]
    task: String,
    /// A TOML file whose fields replace the defaults (`ramm_sim_host::train::distill::DistillConfig`).
    #[arg(long)]
    config: Option<PathBuf>,
    #[command(flatten)]
    run: RunArgs,
}

#[cfg(feature = "train")]
pub fn distill(a: &DistillArgs) -> anyhow::Result<()> {
    use anyhow::{Context, bail};
    use ramm_sim_host::train::config::TaskKind;
    use ramm_sim_host::train::distill::{self, DistillConfig};
    let mut cfg = DistillConfig {
        task: match a.task.as_str() {
            "nav" => TaskKind::Nav,
            "pick" => TaskKind::Pick,
            t => bail!("unknown task {t:?}: nav or pick"),
        },
        ..DistillConfig::default()
    };
    if let Some(p) = &a.config {
        let text = std::fs::read_to_string(p).with_context(|| p.display().to_string())?;
        cfg = cfg.overlay(&text).map_err(|e| anyhow::anyhow!("{}: {}", p.display(), e.0))?;
    }
    if let Some(n) = a.run.iterations {
        cfg.iterations = n;
    }
    let dir = a
        .run
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/distill-{}-seed{}", a.task, cfg.seed)));
    let opts = distill::Options {
        teacher: a.teacher.clone(),
        dir,
        resume: a.run.resume,
        time_limit: a.run.minutes.map(|m| std::time::Duration::from_secs_f64(m * 60.0)),
        quiet: a.run.quiet,
    };
    let out = distill::distill(cfg, &opts)?;
    println!("student: {}", out.display());
    Ok(())
}

#[cfg(not(feature = "train"))]
pub fn distill(_: &DistillArgs) -> anyhow::Result<()> {
    anyhow::bail!(
        "this ramm was built without the `train` feature (libtorch); see the README's training section"
    )
}
