//! The trainer's commands: `ramm train`, `distill`, `critic` and `plot` (built with the `train`
//! feature, i.e. libtorch; `main.rs` gates this module and its command variants).

use std::path::PathBuf;

/// What every run command shares: its length, directory and output.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Override the number of iterations (with --resume: the run's new length).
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

impl RunArgs {
    /// The run control of a run in `dir`.
    fn options(&self, dir: PathBuf) -> ramm_train::runner::Options {
        ramm_train::runner::Options {
            dir,
            resume: self.resume,
            time_limit: self.minutes.map(|m| std::time::Duration::from_secs_f64(m * 60.0)),
            quiet: self.quiet,
            iterations: self.iterations,
            commit: crate::git_commit(),
        }
    }
}

/// Arguments of `ramm train`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Task.
    #[arg(long, value_parser = crate::task_parser(), default_value = "nav")]
    task: ramm_core::obs::Task,
    /// Algorithm and distortion.
    #[arg(long, value_enum, default_value_t = crate::Algo::DppoWang)]
    algo: crate::Algo,
    /// Size profile of the networks and the run.
    #[arg(long, value_parser = crate::profile_parser(), default_value = "cpu")]
    profile: ramm_core::arch::Profile,
    /// A TOML file whose fields replace the preset's.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override the seed.
    #[arg(long)]
    seed: Option<u64>,
    #[command(flatten)]
    run: RunArgs,
}

pub fn main(a: &Args) -> anyhow::Result<()> {
    ramm_train::keep_freed_memory();
    use anyhow::Context;
    use ramm_train::config::TrainConfig;
    use ramm_train::runner;
    let (algo, distortion) = a.algo.risk();
    let mut cfg = TrainConfig::preset(a.task, algo, distortion, a.profile);
    if let Some(p) = &a.config {
        let text = ramm_host::input::read_to_string(p, ramm_host::input::Kind::Config)?;
        cfg = cfg.overlay(&text).with_context(|| p.display().to_string())?;
    }
    if let Some(n) = a.run.iterations {
        cfg.runner.iterations = n;
    }
    if let Some(s) = a.seed {
        cfg.seed = s;
    }
    let dir = a
        .run
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/{}-seed{}", cfg.run_name(), cfg.seed)));
    let opts = a.run.options(dir);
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

/// Arguments of `ramm distill`.
#[derive(Debug, clap::Args)]
pub struct DistillArgs {
    /// The teacher's blob (`<run>/nav-teacher-cpu.rmw`; its manifest `.json` beside it).
    #[arg(long)]
    teacher: PathBuf,
    /// Task (must match the teacher).
    #[arg(long, value_parser = crate::task_parser(), default_value = "nav")]
    task: ramm_core::obs::Task,
    /// A TOML file whose fields replace the defaults (`ramm_train::distill::DistillConfig`).
    #[arg(long)]
    config: Option<PathBuf>,
    #[command(flatten)]
    run: RunArgs,
}

pub fn distill(a: &DistillArgs) -> anyhow::Result<()> {
    ramm_train::keep_freed_memory();
    use anyhow::Context;
    use ramm_train::distill::{self, DistillConfig};
    let mut cfg = DistillConfig { task: a.task, ..DistillConfig::default() };
    if let Some(p) = &a.config {
        let text = ramm_host::input::read_to_string(p, ramm_host::input::Kind::Config)?;
        cfg = cfg.overlay(&text).with_context(|| p.display().to_string())?;
    }
    if let Some(n) = a.run.iterations {
        cfg.runner.iterations = n;
    }
    let dir = a.run.out.clone().unwrap_or_else(|| {
        PathBuf::from(format!("runs/distill-{}-seed{}", a.task.name(), cfg.seed))
    });
    let opts = distill::Options { teacher: a.teacher.clone(), run: a.run.options(dir) };
    let out = distill::distill(cfg, &opts)?;
    println!("student: {}", out.display());
    Ok(())
}

/// Arguments of `ramm critic`.
#[derive(Debug, clap::Args)]
pub struct CriticArgs {
    /// The pick DPPO run directory (its config and checkpoint hold the critic).
    #[arg(long)]
    run: PathBuf,
    /// The run's exported teacher (default: the `.rmw` the run wrote).
    #[arg(long)]
    teacher: Option<PathBuf>,
    /// β values, one episode each.
    #[arg(long, value_delimiter = ',', default_values_t = [-1.0, 0.0, 1.0])]
    betas: Vec<f32>,
    /// A drawn table instead of the hard pick instance.
    #[arg(long)]
    drawn: bool,
    /// Seed of the instance and the rollout.
    #[arg(long, default_value_t = ramm_host::eval::EVAL_SEED)]
    seed: u64,
    /// Rollout number.
    #[arg(long, default_value_t = 0)]
    rollout: u64,
    /// Output prefix: writes `<out>.png` and `<out>.json`.
    #[arg(long, default_value = "runs/critic")]
    out: PathBuf,
}

pub fn critic(a: &CriticArgs) -> anyhow::Result<()> {
    ramm_train::keep_freed_memory();
    use anyhow::Context;
    use ramm_host::policy_file::PolicyFile;
    use ramm_train::inspect;
    let teacher = match &a.teacher {
        Some(t) => t.clone(),
        None => std::fs::read_dir(&a.run)
            .with_context(|| a.run.display().to_string())?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .find(|p| p.extension().is_some_and(|x| x == "rmw"))
            .with_context(|| format!("{} holds no exported teacher (.rmw)", a.run.display()))?,
    };
    let policy = PolicyFile::load("teacher", &teacher)?;
    let traces = inspect::critic_traces(&a.run, &policy, &a.betas, !a.drawn, a.seed, a.rollout)?;
    for t in &traces {
        println!("β {:>5.2}: {} steps, {}, return {:.2}", t.beta, t.steps, t.outcome, t.ret);
        for s in &t.snapshots {
            let q = &s.quantiles;
            println!(
                "    t={:>3} {:<10} mean {:>7.2}  V_β {:>7.2}  q05 {:>7.2}  q50 {:>7.2}  q95 {:>7.2}",
                s.step,
                s.event,
                s.mean,
                s.v_beta,
                q[q.len() / 20],
                q[q.len() / 2],
                q[q.len() * 19 / 20]
            );
        }
    }
    let png = a.out.with_extension("png");
    let json = a.out.with_extension("json");
    if let Some(d) = png.parent() {
        std::fs::create_dir_all(d)?;
    }
    inspect::write_figure(&png, &traces)?;
    ramm_host::atomic::write(&json, serde_json::to_string_pretty(&traces)? + "\n")?;
    println!("wrote {}, {}", png.display(), json.display());
    Ok(())
}

/// Arguments of `ramm plot`.
#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// A run's `log.csv` (training or distillation).
    #[arg(long)]
    log: PathBuf,
    /// Columns to draw (default: the training curves).
    #[arg(long, value_delimiter = ',')]
    columns: Option<Vec<String>>,
    /// Output PNG.
    #[arg(long, default_value = "curves.png")]
    out: PathBuf,
}

pub fn plot(a: &PlotArgs) -> anyhow::Result<()> {
    use ramm_train::log;
    match &a.columns {
        None => log::plot(&a.log, &a.out)?,
        Some(c) => {
            let c: Vec<&str> = c.iter().map(String::as_str).collect();
            log::plot_columns(&a.log, &a.out, &c)?;
        }
    }
    println!("wrote {}", a.out.display());
    Ok(())
}
