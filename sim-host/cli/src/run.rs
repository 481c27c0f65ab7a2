//! `ramm run`: episodes of either task in the simulator, with the scripted controller, a student
//! on the deployment path (`ramm-core`'s control loop, the HAL's cycle and safety layer, the sim
//! backend) or a teacher on its privileged observations, at several β, and an outcome table;
//! `--picture` draws navigation episodes.

use anyhow::{Context, Result, bail};
use ramm_core::obs::{Role, Task};
use ramm_core::weights::Blob;
use ramm_host::hal_sim::{EpisodeId, StudentBuffers, student_episode};
use ramm_host::input;
use ramm_host::policy_file::PolicyFile;
use ramm_sim::env::config::NavConfig;
use ramm_sim::env::nav::{NavOutcome, NavTask, scripted_action};
use ramm_sim::env::rng::Rng;
use ramm_sim::env::vec_env::Env;
use ramm_sim::render::{EpisodeTrace, nav_picture};
use std::path::PathBuf;
use std::sync::Arc;

/// Who drives the robot.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Controller {
    /// The privileged, hand-written controller (shows the task is solvable).
    Scripted,
    /// A student (default for navigation: the shipped one) on the deployment path.
    Student,
    /// A trained teacher (`--weights`) on `ramm-core`, fed the privileged observations
    /// directly (no HAL: the robot has no height scanner).
    Teacher,
}

/// Arguments of `ramm run`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Which task.
    #[arg(long, value_parser = crate::task_parser(), default_value = "nav")]
    task: Task,
    /// Who drives (default: the shipped student for navigation, the scripted picker for pick;
    /// a pick student or teacher needs `--weights`, e.g. `weights/blobs/pick-student-cpu.rmw`).
    #[arg(long, value_enum)]
    controller: Option<Controller>,
    /// Episodes per β.
    #[arg(long, default_value_t = 20)]
    episodes: u64,
    /// β values (Wang); each episode runs at one fixed β.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        value_parser = crate::finite_beta,
        default_values_t = [-1.0, 0.0, 1.0]
    )]
    betas: Vec<f32>,
    /// Curriculum level (navigation 0..9, pick 0..19; default: the top level).
    #[arg(long)]
    level: Option<u32>,
    /// Seed of the episodes (the same seed gives the same rooms at every β).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Task config (TOML); defaults to the paper's settings.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Navigation: write a picture of the first episode of each β (top-down view of the path,
    /// the room, the cylinder's track, and the student's last depth image) to
    /// `<path>-beta<β>.png`; one picture: `--episodes 1 --betas 0`.
    #[arg(long)]
    picture: Option<PathBuf>,
    /// The policy's weights blob (its manifest `.json` beside it); default for the navigation
    /// student: the shipped one.
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Student: how the requested β moves within an episode — `constant`, `switch` (to −β at
    /// tick 30) or `flap` (β and −β on alternate ticks).
    #[arg(long, value_enum, default_value_t = BetaPlanArg::Constant)]
    beta_plan: BetaPlanArg,
    /// Student: the control loop's β rule — `free`, `rate` (at most 1 per second) or `episode`
    /// (β changes only at an episode start); default: the deployed rule.
    #[arg(long, value_enum)]
    beta_rule: Option<BetaRuleArg>,
}

/// `--beta-plan`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BetaPlanArg {
    /// β throughout.
    Constant,
    /// β, then −β from tick 30.
    Switch,
    /// β and −β on alternate ticks.
    Flap,
}

/// `--beta-rule`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BetaRuleArg {
    /// Every tick takes the requested β.
    Free,
    /// β moves by at most 1 per second.
    Rate,
    /// β changes only at an episode start.
    Episode,
}

/// The tick at which `--beta-plan switch` switches.
const SWITCH_TICK: u32 = 30;

/// Loads a navigation config from a TOML file, or the defaults.
pub fn load_config(path: Option<&PathBuf>) -> Result<NavConfig> {
    match path {
        None => Ok(NavConfig::default()),
        Some(p) => {
            let text = input::read_to_string(p, input::Kind::Config)?;
            NavConfig::from_toml(&text).with_context(|| format!("in {}", p.display()))
        }
    }
}

#[derive(Default)]
struct Tally {
    n: u32,
    outcomes: [u32; 4],
    ret: f64,
    steps_to_success: f64,
    steps: f64,
    twist_change: f64,
}

/// Runs `ramm run`.
pub fn main(args: &Args) -> Result<()> {
    if args.task == Task::Pick {
        return pick(args, args.controller.unwrap_or(Controller::Scripted));
    }
    nav(args, args.controller.unwrap_or(Controller::Student))
}

fn nav(args: &Args, controller: Controller) -> Result<()> {
    let cfg = Arc::new(load_config(args.config.as_ref())?);
    let level = args.level.unwrap_or(cfg.levels - 1);
    if level >= cfg.levels {
        bail!("--level {level} is beyond the {} curriculum levels", cfg.levels);
    }
    if controller == Controller::Teacher && args.weights.is_none() {
        bail!(
            "--controller teacher needs --weights <teacher blob> (e.g. weights/blobs/nav-teacher-cpu-wang.rmw)"
        );
    }
    let policy = match &args.weights {
        Some(p) => PolicyFile::load("policy", p)?,
        None => PolicyFile::shipped_nav_student("student"),
    };
    let role = if controller == Controller::Teacher { Role::Teacher } else { Role::Student };
    policy.expect(Task::Navigation, role)?;
    let blob = policy.blob();
    let manifest = policy.manifest();
    let risk = policy.risk;
    println!(
        "navigation, level {}, {} episodes per β, controller: {:?}",
        level, args.episodes, controller
    );
    if controller == Controller::Student && !manifest.provenance.trained {
        println!(
            "note: the shipped student is UNTRAINED ({}): expect time-outs and collisions",
            manifest.provenance.source
        );
    }
    println!();
    println!(
        "{:>6} {:>5} {:>8} {:>9} {:>9} {:>9} {:>9} {:>12} {:>12}",
        "β",
        "eps",
        "success",
        "cylinder",
        "obstacle",
        "time-out",
        "return",
        "steps→goal",
        "Δtwist/tick"
    );
    let mut policy_buffers = StudentBuffers::new(policy.spec);
    for &beta in &args.betas {
        let mut t = Tally::default();
        for ep in 0..args.episodes {
            let (outcome, ret, steps, trace, task) = match controller {
                Controller::Scripted => scripted_episode(&cfg, level, args.seed, ep, beta),
                Controller::Teacher => {
                    // As the control loop does for a student: β clamped to the trained range.
                    let b = beta.max(risk.beta_min).min(risk.beta_max);
                    teacher_episode(&cfg, level, args.seed, ep, b, policy.spec, &blob)?
                }
                Controller::Student => {
                    use ramm_core::control::BetaRule;
                    use ramm_host::hal_sim::BetaPlan;
                    let id = EpisodeId {
                        beta_plan: match args.beta_plan {
                            BetaPlanArg::Constant => BetaPlan::Constant,
                            BetaPlanArg::Switch => BetaPlan::Switch(SWITCH_TICK),
                            BetaPlanArg::Flap => BetaPlan::Flap,
                        },
                        beta_rule: match args.beta_rule {
                            None => BetaRule::HSR,
                            Some(BetaRuleArg::Free) => BetaRule::Free,
                            Some(BetaRuleArg::Rate) => BetaRule::RateLimited(1.0),
                            Some(BetaRuleArg::Episode) => BetaRule::EpisodeStart,
                        },
                        ..EpisodeId::new(level, args.seed, ep, beta)
                    };
                    let range = risk.beta_range();
                    let mut trace = EpisodeTrace::default();
                    let e = student_episode::<NavTask>(
                        &cfg,
                        id,
                        &blob,
                        range,
                        &mut policy_buffers,
                        Some(&mut |t: &NavTask| trace.record(t)),
                        None,
                    )?;
                    t.twist_change += e.twist_change;
                    t.steps += f64::from(e.steps);
                    (e.outcome, e.ret, e.steps, trace, e.task)
                }
            };
            let k = match outcome {
                NavOutcome::Success => 0,
                NavOutcome::HitCylinder => 1,
                NavOutcome::HitEnvironment => 2,
                NavOutcome::TimeOut | NavOutcome::Running => 3,
            };
            t.n += 1;
            t.outcomes[k] += 1;
            t.ret += ret;
            if k == 0 {
                t.steps_to_success += f64::from(steps);
            }
            if ep == 0
                && let Some(p) = &args.picture
            {
                let mut task = task;
                let path = PathBuf::from(format!("{}-beta{beta}.png", p.display()));
                task.render_depth_now();
                let pic = nav_picture(&task, &trace, task.depth(), 80.0);
                pic.write_png(std::io::BufWriter::new(std::fs::File::create(&path)?))?;
            }
        }
        let pct = |k: usize| 100.0 * f64::from(t.outcomes[k]) / f64::from(t.n.max(1));
        let stg = if t.outcomes[0] > 0 {
            format!("{:.0}", t.steps_to_success / f64::from(t.outcomes[0]))
        } else {
            "-".into()
        };
        // The commanded twist's mean change per tick (student: through the HAL; "-" otherwise).
        let jerk =
            if t.steps > 0.0 { format!("{:.4}", t.twist_change / t.steps) } else { "-".into() };
        println!(
            "{:>6.2} {:>5} {:>7.0}% {:>8.0}% {:>8.0}% {:>8.0}% {:>9.2} {:>12} {:>12}",
            beta,
            t.n,
            pct(0),
            pct(1),
            pct(2),
            pct(3),
            t.ret / f64::from(t.n.max(1)),
            stg,
            jerk
        );
    }
    Ok(())
}

/// `ramm run --task pick`: the scripted picker, a pick student on the deployment path (control
/// loop, HAL, sim backend) or a pick teacher on its privileged observations.
fn pick(args: &Args, controller: Controller) -> Result<()> {
    use ramm_core::obs::PICK_ACTIONS;
    use ramm_sim::env::pick::config::PickConfig;
    use ramm_sim::env::pick::scripted::ScriptedPicker;
    use ramm_sim::env::pick::task::{PickOutcome, PickTask};
    if args.picture.is_some() {
        bail!("--picture draws navigation episodes; pick has no picture");
    }
    let cfg = match &args.config {
        None => PickConfig::default(),
        Some(p) => {
            let text = input::read_to_string(p, input::Kind::Config)?;
            PickConfig::from_toml(&text).with_context(|| format!("in {}", p.display()))?
        }
    };
    let cfg = Arc::new(cfg);
    let level = args.level.unwrap_or(cfg.levels - 1);
    if level >= cfg.levels {
        bail!("--level {level} is beyond the {} curriculum levels", cfg.levels);
    }
    let policy = match (controller, &args.weights) {
        (Controller::Scripted, None) => None,
        (Controller::Scripted, Some(_)) => bail!("--weights needs --controller student or teacher"),
        (c, None) => {
            let (who, file) = match c {
                Controller::Teacher => ("teacher", "pick-teacher-cpu-wang"),
                _ => ("student", "pick-student-cpu"),
            };
            bail!("--controller {who} on pick needs --weights (e.g. weights/blobs/{file}.rmw)")
        }
        (c, Some(p)) => {
            let role = if c == Controller::Teacher { Role::Teacher } else { Role::Student };
            let policy = PolicyFile::load("policy", p)?;
            policy.expect(Task::Pick, role)?;
            Some(policy)
        }
    };
    println!("pick, level {level}, {} episodes per β, controller: {:?}", args.episodes, controller);
    println!();
    println!(
        "{:>6} {:>5} {:>8} {:>8} {:>9} {:>11} {:>9} {:>12} {:>10}",
        "β", "eps", "grasped", "lifted", "at goal", "terminated", "return", "steps→goal", "safe/ep"
    );
    // Who drives, set up once: the blob parsed (its CRC checked) and a student's buffers made
    // before the first episode.
    enum Driver<'p> {
        Scripted,
        Student(&'p PolicyFile, Blob<'p>, StudentBuffers),
        Teacher(&'p PolicyFile, Blob<'p>),
    }
    let mut driver = match &policy {
        None => Driver::Scripted,
        Some(p) if p.role() == Role::Student => {
            Driver::Student(p, p.blob(), StudentBuffers::new(p.spec))
        }
        Some(p) => Driver::Teacher(p, p.blob()),
    };
    for &beta in &args.betas {
        let (mut n, mut grasped, mut lifted, mut at_goal, mut terminated) =
            (0u32, 0u32, 0u32, 0u32, 0u32);
        let (mut ret, mut to_goal) = (0.0f64, 0.0f64);
        // Student: ticks on which the control loop or the HAL's safety layer overrode the policy.
        let mut safe: Option<u64> = None;
        for ep in 0..args.episodes {
            let (task, r) = match &mut driver {
                Driver::Scripted => {
                    let (mut task, mut rng) =
                        started(PickTask::new(cfg.clone()), level, args.seed, ep);
                    task.set_beta(beta);
                    let mut script = ScriptedPicker::new();
                    let mut r = 0.0f64;
                    loop {
                        let a: [f32; PICK_ACTIONS] = script.action(&task);
                        let s = task.step(&a, &mut rng);
                        r += f64::from(s.reward);
                        if s.terminated || s.truncated {
                            break;
                        }
                    }
                    (task, r)
                }
                Driver::Student(p, blob, b) => {
                    let id = EpisodeId::new(level, args.seed, ep, beta);
                    let range = p.risk.beta_range();
                    let e = student_episode::<PickTask>(&cfg, id, blob, range, b, None, None)?;
                    *safe.get_or_insert(0) += e.safe_ticks + e.hal_stops;
                    (e.task, e.ret)
                }
                Driver::Teacher(p, blob) => {
                    let (mut task, mut rng) =
                        started(PickTask::new(cfg.clone()), level, args.seed, ep);
                    // As the control loop does for a student: β clamped to the trained range.
                    task.set_beta(p.applied_beta(beta));
                    let (r, _, _) = ramm_host::eval::play(
                        &mut task,
                        p.spec,
                        blob,
                        &mut rng,
                        |t| &t.terms().0,
                        |_| {},
                    )?;
                    (task, r)
                }
            };
            let e = task.episode();
            ret += r;
            n += 1;
            grasped += u32::from(e.grasped_ever);
            lifted += u32::from(e.lifted_ever);
            if let Some(s) = e.first_success {
                at_goal += 1;
                to_goal += f64::from(s);
            }
            terminated +=
                u32::from(!matches!(task.outcome(), PickOutcome::TimeOut | PickOutcome::Running));
        }
        let pct = |k: u32| 100.0 * f64::from(k) / f64::from(n.max(1));
        let stg =
            if at_goal > 0 { format!("{:.0}", to_goal / f64::from(at_goal)) } else { "-".into() };
        let safe = safe.map_or("-".into(), |k| format!("{:.2}", k as f64 / f64::from(n.max(1))));
        println!(
            "{:>6.2} {:>5} {:>7.0}% {:>7.0}% {:>8.0}% {:>10.0}% {:>9.2} {:>12} {:>10}",
            beta,
            n,
            pct(grasped),
            pct(lifted),
            pct(at_goal),
            pct(terminated),
            ret / f64::from(n.max(1)),
            stg,
            safe
        );
    }
    Ok(())
}

type Episode = (NavOutcome, f64, u32, EpisodeTrace, NavTask);

/// `task` at curriculum `level`, reset into episode `ep` of `seed` (the stream a student's
/// [`ramm_host::hal_sim::TaskWorld`] resets with), and the episode's stream to step it with.
fn started<T: Env>(mut task: T, level: u32, seed: u64, ep: u64) -> (T, Rng) {
    task.set_level(level);
    let mut rng = Rng::for_episode(seed, 0, ep);
    task.reset(&mut rng);
    (task, rng)
}

/// One episode of a teacher on `ramm-core`, stepping the task directly with its privileged
/// (noisy) actor observations.
fn teacher_episode(
    cfg: &Arc<NavConfig>,
    level: u32,
    seed: u64,
    ep: u64,
    beta: f32,
    spec: &'static ramm_core::arch::PolicySpec,
    blob: &Blob<'_>,
) -> Result<Episode> {
    let (mut task, mut rng) = started(NavTask::new(cfg.clone()), level, seed, ep);
    task.set_beta(beta);
    let mut trace = EpisodeTrace::default();
    let (ret, steps, _) = ramm_host::eval::play(
        &mut task,
        spec,
        blob,
        &mut rng,
        |t| &t.terms().0,
        |t| trace.record(t),
    )?;
    trace.record(&task);
    Ok((task.outcome(), ret, steps, trace, task))
}

/// One episode of the scripted controller, stepping the task directly.
fn scripted_episode(cfg: &Arc<NavConfig>, level: u32, seed: u64, ep: u64, beta: f32) -> Episode {
    let (mut task, mut rng) = started(NavTask::new(cfg.clone()), level, seed, ep);
    task.set_beta(beta);
    let mut trace = EpisodeTrace::default();
    let (mut ret, mut steps) = (0.0f64, 0u32);
    loop {
        trace.record(&task);
        let r = task.step(&scripted_action(&task), &mut rng);
        ret += f64::from(r.reward);
        steps += 1;
        if r.terminated || r.truncated {
            break;
        }
    }
    trace.record(&task);
    (task.outcome(), ret, steps, trace, task)
}
