//! The per-iteration training log (`log.csv`) and its curves (`curves.png`).
//!
//! `curves.png` is a 3 × 2 grid of panels, each the column over iterations, scaled to its own
//! range (the values are in the CSV): row 1 mean episode return, success rate, success rate at
//! the top curriculum level; row 2 mean curriculum level, KL, value loss.

use super::ppo::IterStats;
use anyhow::{Context, Result};
use ramm_sim::env::vec_env::EpisodeInfo;
use std::io::Write;
use std::path::Path;

/// One row of the log.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Row {
    /// Iterations completed.
    pub iteration: u32,
    /// Wall time of the run so far (s, across resumes).
    pub wall_s: f64,
    /// Env steps so far.
    pub samples: u64,
    /// Seconds of this iteration.
    pub iter_s: f64,
    /// Env steps per second of this iteration (collection and update).
    pub samples_per_s: f64,
    /// Simulator seconds of this iteration.
    pub sim_s: f64,
    /// Rollout inference seconds.
    pub infer_s: f64,
    /// Target and update seconds.
    pub update_s: f64,
    /// Episodes finished in the rollout.
    pub episodes: u32,
    /// Their mean return.
    pub mean_return: f64,
    /// Their success rate.
    pub success_rate: f64,
    /// Mean curriculum level of the envs.
    pub mean_level: f64,
    /// Episodes finished at the top level.
    pub top_episodes: u32,
    /// Their success rate.
    pub top_success_rate: f64,
    /// Mean KL.
    pub kl: f64,
    /// Learning rate.
    pub lr: f64,
    /// Surrogate loss.
    pub surrogate: f64,
    /// Value loss.
    pub value_loss: f64,
    /// Entropy.
    pub entropy: f64,
    /// Mean action std.
    pub action_std: f64,
    /// Mean gradient norm before clipping.
    pub grad_norm: f64,
}

const HEADER: &str = "iteration,wall_s,samples,iter_s,samples_per_s,sim_s,infer_s,update_s,episodes,mean_return,success_rate,mean_level,top_episodes,top_success_rate,kl,lr,surrogate,value_loss,entropy,action_std,grad_norm";

impl Row {
    /// The row of an iteration.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        iteration: u32,
        wall_s: f64,
        samples: u64,
        iter_s: f64,
        per_iter: u64,
        s: &IterStats,
        episodes: &[EpisodeInfo],
        levels: &[u32],
        top: u32,
    ) -> Self {
        let n = episodes.len().max(1) as f64;
        let top_eps: Vec<_> = episodes.iter().filter(|e| e.level >= top).collect();
        Self {
            iteration,
            wall_s,
            samples,
            iter_s,
            samples_per_s: per_iter as f64 / iter_s.max(1e-9),
            sim_s: s.sim_s,
            infer_s: s.infer_s,
            update_s: s.update_s,
            episodes: episodes.len() as u32,
            mean_return: episodes.iter().map(|e| f64::from(e.ret)).sum::<f64>() / n,
            success_rate: episodes.iter().filter(|e| e.success).count() as f64 / n,
            mean_level: levels.iter().map(|&l| f64::from(l)).sum::<f64>()
                / levels.len().max(1) as f64,
            top_episodes: top_eps.len() as u32,
            top_success_rate: top_eps.iter().filter(|e| e.success).count() as f64
                / top_eps.len().max(1) as f64,
            kl: s.kl,
            lr: s.lr,
            surrogate: s.surrogate,
            value_loss: s.value_loss,
            entropy: s.entropy,
            action_std: s.action_std,
            grad_norm: s.grad_norm,
        }
    }

    fn csv(&self) -> String {
        format!(
            "{},{:.3},{},{:.4},{:.1},{:.4},{:.4},{:.4},{},{:.5},{:.5},{:.4},{},{:.5},{:.6},{:.3e},{:.6},{:.6},{:.5},{:.5},{:.5}",
            self.iteration,
            self.wall_s,
            self.samples,
            self.iter_s,
            self.samples_per_s,
            self.sim_s,
            self.infer_s,
            self.update_s,
            self.episodes,
            self.mean_return,
            self.success_rate,
            self.mean_level,
            self.top_episodes,
            self.top_success_rate,
            self.kl,
            self.lr,
            self.surrogate,
            self.value_loss,
            self.entropy,
            self.action_std,
            self.grad_norm
        )
    }
}

/// Creates `path` with the header.
///
/// # Errors
/// I/O.
pub fn create(path: &Path) -> Result<()> {
    ramm_host::atomic::write(path, format!("{HEADER}\n"))
}

/// Appends a row.
///
/// # Errors
/// I/O.
pub fn append(path: &Path, row: &Row) -> Result<()> {
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .with_context(|| path.display().to_string())?;
    writeln!(f, "{}", row.csv())?;
    Ok(())
}

/// Keeps only the rows of iterations `≤ iteration` (a resumed run drops rows written after its
/// checkpoint).
///
/// # Errors
/// I/O.
pub fn truncate(path: &Path, iteration: u32) -> Result<()> {
    let text = ramm_host::input::read_to_string(path, ramm_host::input::Kind::Log)
        .unwrap_or_else(|_| format!("{HEADER}\n"));
    let mut out = String::new();
    for (i, line) in text.lines().enumerate() {
        let keep = i == 0
            || line
                .split(',')
                .next()
                .and_then(|s| s.parse::<u32>().ok())
                .is_some_and(|it| it <= iteration);
        if keep {
            out.push_str(line);
            out.push('\n');
        }
    }
    ramm_host::atomic::write(path, out)
}

/// Reads a column of the log by name.
///
/// # Errors
/// I/O or an unknown column.
pub fn column(path: &Path, name: &str) -> Result<Vec<f64>> {
    let text = ramm_host::input::read_to_string(path, ramm_host::input::Kind::Log)?;
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default();
    let idx =
        header.split(',').position(|h| h == name).with_context(|| format!("no column {name}"))?;
    Ok(lines.filter_map(|l| l.split(',').nth(idx).and_then(|v| v.parse().ok())).collect())
}

/// Draws the training curves of `log` into `png` (the panels of the module docs).
///
/// # Errors
/// I/O.
pub fn plot(log: &Path, png: &Path) -> Result<()> {
    plot_columns(
        log,
        png,
        &["mean_return", "success_rate", "top_success_rate", "mean_level", "kl", "value_loss"],
    )
}

/// Draws the named columns of a CSV log into `png`, one panel each (titled by the column,
/// against the iteration), three per row.
///
/// # Errors
/// I/O or an unknown column.
pub fn plot_columns(log: &Path, png: &Path, columns: &[&str]) -> Result<()> {
    use ramm_sim::render::chart::{PALETTE, Panel, Point, Series, figure};
    let iterations = column(log, "iteration")?;
    let mut panels = Vec::new();
    for (k, name) in columns.iter().enumerate() {
        let ys = column(log, name)?;
        let points = iterations
            .iter()
            .zip(&ys)
            .filter(|(_, y)| y.is_finite())
            .map(|(&x, &y)| Point { x, y, interval: None })
            .collect();
        panels.push(Panel {
            title: name.replace('_', " "),
            x_label: "iteration".into(),
            series: vec![Series {
                label: String::new(),
                colour: PALETTE[k % PALETTE.len()],
                points,
            }],
            zero_line: false,
        });
    }
    let f = std::fs::File::create(png).with_context(|| png.display().to_string())?;
    Ok(figure(&panels, 3).write_png(std::io::BufWriter::new(f))?)
}
