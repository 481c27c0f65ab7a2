//! Summaries of evaluated rollouts, their JSON and CSV files, and the figures.

use super::stats::{Interval, cvar, iqm, mean, stratified_bootstrap};
use super::{Protocol, Rollout, TaskMetrics};
use crate::policy_file::PolicyFile;
use anyhow::{Context, Result};
use ramm_core::obs::Task;
use ramm_sim::render::chart::{PALETTE, Panel, Point, Series, figure};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// Confidence of every interval.
pub const CONFIDENCE: f64 = 0.95;
/// α of the reported CVaR of return.
pub const CVAR_ALPHA: f64 = 0.2;

/// Mean and IQM of one metric, each with its interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// Mean over the rollouts where the metric is defined.
    pub mean: Interval,
    /// Interquartile mean.
    pub iqm: Interval,
}

/// A policy's results at one β.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BetaResult {
    /// β requested.
    pub beta: f32,
    /// β the policy ran at (clamped to its trained range).
    pub applied_beta: f32,
    /// Rollouts.
    pub n: usize,
    /// Outcome counts.
    pub outcomes: BTreeMap<String, usize>,
    /// Per metric ([`TaskMetrics::metric_names`]).
    pub metrics: BTreeMap<String, Estimate>,
    /// 20 % CVaR of the return.
    pub cvar20_return: Interval,
    /// Mean per-term reward sums ([`TaskMetrics::term_names`]).
    pub terms: BTreeMap<String, Interval>,
}

/// Splits one column of `rollouts` into strata by instance.
fn strata(rollouts: &[Rollout], column: impl Fn(&Rollout) -> f64) -> Vec<Vec<f64>> {
    let n = rollouts.iter().map(|r| r.instance as usize + 1).max().unwrap_or(0);
    let mut s = vec![Vec::new(); n];
    for r in rollouts {
        s[r.instance as usize].push(column(r));
    }
    s.retain(|v| !v.is_empty());
    s
}

/// Summarises one policy's `rollouts` at `beta` with `reps` bootstrap replicates.
pub fn summarise(
    task: Task,
    rollouts: &[Rollout],
    beta: f32,
    applied_beta: f32,
    reps: usize,
    seed: u64,
) -> BetaResult {
    let boot =
        |s: &[Vec<f64>], f: fn(&[f64]) -> f64| stratified_bootstrap(s, f, reps, CONFIDENCE, seed);
    let mut metrics = BTreeMap::new();
    for (k, name) in task.metric_names().iter().enumerate() {
        let s = strata(rollouts, |r| r.metrics[k]);
        metrics.insert(name.to_string(), Estimate { mean: boot(&s, mean), iqm: boot(&s, iqm) });
    }
    let ret = task.metric_names().iter().position(|n| *n == "return").expect("a return metric");
    let cvar20 = stratified_bootstrap(
        &strata(rollouts, |r| r.metrics[ret]),
        |x| cvar(x, CVAR_ALPHA),
        reps,
        CONFIDENCE,
        seed,
    );
    let terms = task
        .term_names()
        .iter()
        .enumerate()
        .map(|(k, name)| (name.to_string(), boot(&strata(rollouts, |r| r.terms[k]), mean)))
        .collect();
    let mut outcomes = BTreeMap::new();
    for r in rollouts {
        *outcomes.entry(r.outcome.to_string()).or_insert(0) += 1;
    }
    BetaResult {
        beta,
        applied_beta,
        n: rollouts.len(),
        outcomes,
        metrics,
        cvar20_return: cvar20,
        terms,
    }
}

/// Teacher − student per-term reward differences, paired by (instance, rollout).
///
/// # Errors
/// The two evaluations did not play the same rollouts.
pub fn term_differences(
    task: Task,
    teacher: &[Rollout],
    student: &[Rollout],
    reps: usize,
    seed: u64,
) -> Result<BTreeMap<String, Interval>> {
    let same = teacher.len() == student.len()
        && teacher
            .iter()
            .zip(student)
            .all(|(a, b)| (a.instance, a.rollout) == (b.instance, b.rollout));
    anyhow::ensure!(same, "teacher and student were evaluated on different rollouts");
    let diffs: Vec<Rollout> = teacher
        .iter()
        .zip(student)
        .map(|(a, b)| Rollout {
            terms: a.terms.iter().zip(&b.terms).map(|(x, y)| x - y).collect(),
            ..a.clone()
        })
        .collect();
    let out = task
        .term_names()
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let s = strata(&diffs, |r| r.terms[k]);
            (name.to_string(), stratified_bootstrap(&s, mean, reps, CONFIDENCE, seed))
        })
        .collect();
    Ok(out)
}

/// One evaluated policy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolicyReport {
    /// Label.
    pub label: String,
    /// Blob path.
    pub path: String,
    /// Architecture.
    pub arch: String,
    /// Trained distortion.
    pub distortion: String,
    /// Trained β range.
    pub beta_range: [f32; 2],
    /// trained, source, run, commit.
    pub provenance: [String; 4],
    /// The schedule point (training env-steps) whose reward weights scored the rollouts.
    pub reward_env_steps: u64,
    /// Results by β.
    pub results: Vec<BetaResult>,
}

impl PolicyReport {
    /// The report of `p`, scored with the reward at `reward_env_steps`, with `results`.
    pub fn new(p: &PolicyFile, reward_env_steps: u64, results: Vec<BetaResult>) -> Self {
        Self {
            label: p.label.clone(),
            path: p.path.clone(),
            arch: p.spec.name().to_string(),
            distortion: format!("{:?}", p.risk.distortion).to_lowercase(),
            beta_range: [p.risk.beta_min, p.risk.beta_max],
            provenance: p.provenance.clone(),
            reward_env_steps,
            results,
        }
    }
}

/// Teacher − student differences by β.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DifferenceReport {
    /// Teacher label.
    pub teacher: String,
    /// Student label.
    pub student: String,
    /// β and the per-term differences.
    pub by_beta: Vec<(f32, BTreeMap<String, Interval>)>,
}

/// Everything `ramm eval` writes to `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// The protocol.
    pub protocol: Protocol,
    /// Bootstrap replicates per interval.
    pub bootstrap_reps: usize,
    /// Confidence of the intervals.
    pub confidence: f64,
    /// Policies.
    pub policies: Vec<PolicyReport>,
    /// Teacher − student differences.
    pub differences: Vec<DifferenceReport>,
}

/// Writes `report` as pretty JSON.
///
/// # Errors
/// I/O.
pub fn write_json(path: &Path, report: &Report) -> Result<()> {
    let text = serde_json::to_string_pretty(report)?;
    crate::atomic::write(path, text + "\n")
}

/// Reads a summary that [`write_json`] wrote.
///
/// # Errors
/// I/O, or a file that is not such a summary (the error names the field).
pub fn read_json(path: &Path) -> Result<Report> {
    let text = crate::input::read_to_string(path, crate::input::Kind::Log)?;
    serde_json::from_str(&text)
        .with_context(|| format!("{}: not an evaluation summary", path.display()))
}

/// Appends the rows of one policy's rollouts at one β to the CSV text `out` (with the header
/// first when `out` is empty).
pub fn csv_rows(out: &mut String, task: Task, label: &str, beta: f32, rollouts: &[Rollout]) {
    if out.is_empty() {
        out.push_str("policy,beta,instance,rollout,outcome");
        for n in task.metric_names() {
            let _ = write!(out, ",{n}");
        }
        for n in task.term_names() {
            let _ = write!(out, ",term_{n}");
        }
        out.push('\n');
    }
    for r in rollouts {
        let _ = write!(out, "{label},{beta},{},{},{}", r.instance, r.rollout, r.outcome);
        for v in r.metrics.iter().chain(&r.terms) {
            let _ = if v.is_nan() { write!(out, ",") } else { write!(out, ",{v}") };
        }
        out.push('\n');
    }
}

fn series(
    report: &Report,
    value: impl Fn(&BetaResult) -> (f64, Option<(f64, f64)>),
) -> Vec<Series> {
    let labelled: Vec<(String, &PolicyReport)> =
        report.policies.iter().map(|p| (p.label.clone(), p)).collect();
    series_of(&labelled, value)
}

/// One series per labelled policy, of `value` against β, coloured in turn.
fn series_of(
    policies: &[(String, &PolicyReport)],
    value: impl Fn(&BetaResult) -> (f64, Option<(f64, f64)>),
) -> Vec<Series> {
    policies
        .iter()
        .enumerate()
        .map(|(k, (label, p))| Series {
            label: label.clone(),
            colour: PALETTE[k % PALETTE.len()],
            points: p
                .results
                .iter()
                .map(|r| {
                    let (y, interval) = value(r);
                    Point { x: f64::from(r.beta), y, interval }
                })
                .collect(),
        })
        .collect()
}

/// The risk figure: success, the task's failure rate ([`TaskMetrics::failure_name`]) and the
/// CVaR-20 of return against β, one series per policy of every summary (labelled
/// `<label> <policy>`, or `<label>` alone for a summary of one policy), so teacher and student
/// and several instance seeds sit side by side. Writes `png`.
///
/// # Errors
/// No summary, summaries of different tasks, or I/O.
pub fn risk_figure(png: &Path, summaries: &[(String, Report)]) -> Result<()> {
    let Some((_, first)) = summaries.first() else { anyhow::bail!("no summary to draw") };
    let task = first.protocol.task;
    if let Some((label, _)) = summaries.iter().find(|(_, r)| r.protocol.task != task) {
        anyhow::bail!("{label}: a summary of another task than the first one's ({task:?})");
    }
    let failure = task.failure_name();
    let mut labelled: Vec<(String, &PolicyReport)> = Vec::new();
    for (label, r) in summaries {
        for p in &r.policies {
            if let Some(m) = ["success", failure]
                .into_iter()
                .find(|m| p.results.iter().any(|b| !b.metrics.contains_key(*m)))
            {
                anyhow::bail!(
                    "{label}: policy {} has no `{m}` metric (a summary older than the metric: \
                     evaluate it again)",
                    p.label
                );
            }
            let name =
                if r.policies.len() == 1 { label.clone() } else { format!("{label} {}", p.label) };
            labelled.push((name, p));
        }
    }
    let panel = |title: String, s: Vec<Series>, zero_line: bool| Panel {
        title,
        x_label: "β".into(),
        series: s,
        zero_line,
    };
    let panels = [
        panel(
            "success (%)".into(),
            series_of(&labelled, |r| with_interval(r.metrics["success"].mean, 100.0)),
            false,
        ),
        panel(
            format!("{failure} (%)"),
            series_of(&labelled, |r| with_interval(r.metrics[failure].mean, 100.0)),
            false,
        ),
        panel(
            "CVaR-20 of return".into(),
            series_of(&labelled, |r| with_interval(r.cvar20_return, 1.0)),
            true,
        ),
    ];
    if let Some(d) = png.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d)?;
    }
    write_png(png, &panels, 3)
}

fn with_interval(i: Interval, scale: f64) -> (f64, Option<(f64, f64)>) {
    (scale * i.point, Some((scale * i.lo, scale * i.hi)))
}

fn write_png(path: &Path, panels: &[Panel], cols: usize) -> Result<()> {
    let f = std::fs::File::create(path).with_context(|| path.display().to_string())?;
    Ok(figure(panels, cols).write_png(std::io::BufWriter::new(f))?)
}

/// Writes the figures into `dir`: `rates.png` (task rates against β), `returns.png` (mean
/// return, its IQM and CVaR-20, time to success, with intervals) and, per teacher–student
/// pair, `terms-<teacher>-<student>.png`; returns the paths.
///
/// # Errors
/// I/O.
pub fn figures(dir: &Path, report: &Report) -> Result<Vec<std::path::PathBuf>> {
    let task = report.protocol.task;
    let mut written = Vec::new();
    let panel = |title: &str, s: Vec<Series>, zero: bool| Panel {
        title: title.to_string(),
        x_label: "β".into(),
        series: s,
        zero_line: zero,
    };
    let rates: Vec<Panel> = task
        .rate_names()
        .iter()
        .map(|n| {
            panel(
                &format!("{n} (%)"),
                series(report, |r| with_interval(r.metrics[*n].mean, 100.0)),
                false,
            )
        })
        .collect();
    let path = dir.join("rates.png");
    write_png(&path, &rates, 2)?;
    written.push(path);
    let returns = vec![
        panel(
            "mean return",
            series(report, |r| with_interval(r.metrics["return"].mean, 1.0)),
            true,
        ),
        panel("CVaR-20 of return", series(report, |r| with_interval(r.cvar20_return, 1.0)), true),
        panel(
            "IQM of return",
            series(report, |r| with_interval(r.metrics["return"].iqm, 1.0)),
            true,
        ),
        panel(
            "time to success (s)",
            series(report, |r| with_interval(r.metrics["time_to_success_s"].mean, 1.0)),
            false,
        ),
    ];
    let path = dir.join("returns.png");
    write_png(&path, &returns, 2)?;
    written.push(path);
    for d in &report.differences {
        let panels: Vec<Panel> = task
            .term_names()
            .iter()
            .map(|n| Panel {
                title: format!("{n}: teacher - student"),
                x_label: "β".into(),
                series: vec![Series {
                    label: format!("{} - {}", d.teacher, d.student),
                    colour: PALETTE[0],
                    points: d
                        .by_beta
                        .iter()
                        .map(|(b, t)| {
                            let (y, interval) = with_interval(t[*n], 1.0);
                            Point { x: f64::from(*b), y, interval }
                        })
                        .collect(),
                }],
                zero_line: true,
            })
            .collect();
        let path = dir.join(format!("terms-{}-{}.png", d.teacher, d.student));
        write_png(&path, &panels, 4)?;
        written.push(path);
    }
    Ok(written)
}

/// The outcome table printed by `ramm eval`.
pub fn table(report: &Report) -> String {
    let task = report.protocol.task;
    let rates = task.rate_names();
    let mut s = format!("{:<22} {:>6} {:>5}", "policy", "β", "n");
    for n in rates {
        let _ = write!(s, " {:>17}", n);
    }
    let _ = writeln!(s, " {:>21} {:>21}", "return", "CVaR-20");
    for p in &report.policies {
        for r in &p.results {
            let _ = write!(s, "{:<22} {:>6.2} {:>5}", p.label, r.beta, r.n);
            for n in rates {
                let m = r.metrics[*n].mean;
                let _ = write!(
                    s,
                    " {:>5.1}% [{:>4.1},{:>4.1}]",
                    100.0 * m.point,
                    100.0 * m.lo,
                    100.0 * m.hi
                );
            }
            let m = r.metrics["return"].mean;
            let c = r.cvar20_return;
            let _ = writeln!(
                s,
                " {:>6.2} [{:>5.2},{:>5.2}] {:>6.2} [{:>5.2},{:>5.2}]",
                m.point, m.lo, m.hi, c.point, c.lo, c.hi
            );
        }
    }
    s
}
