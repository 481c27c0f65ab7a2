//! `ramm`: the command-line program of ramm's host side.
//!
//! ```text
//! ramm run        episodes in the simulator (scripted, student or teacher), an outcome table, pictures
//! ramm replay     the shipped student through the 30 Hz control loop on the reference input
//! ramm bench      time the control step and compare it with this machine's roofline
//! ramm export     write a weights blob + manifest (untrained, int8, ONNX)
//! ramm eval       the paper's evaluation protocol: rollouts per β, intervals, summary, figures
//! ramm figure     success, failure rate and CVaR-20 against β from recorded summaries
//! ramm train      train a teacher with PPO or distributional PPO (feature `train`: libtorch)
//! ramm distill    distil a teacher into the depth student by DAgger (feature `train`)
//! ramm deploy     the navigation student on a real HSR-B over ROS 1
//! ramm sim-ros    the simulated HSR-B behind a ROS 1 façade (the robot side of deploy)
//! ramm replay-bag a recorded deploy session through the controller again, commands compared
//! ```

mod bench;
mod deploy;
mod depth_send;
mod eval_cmd;
mod export;
mod quantize_cmd;
mod replay;
mod run;
mod session;
mod sim_ros;
#[cfg(feature = "train")]
mod train_cmd;

// The simulator is `ramm_sim`, the deployment path `ramm_host`, the trainer `ramm_train`; the
// command modules live beside this file.

use clap::{Parser, Subcommand};
use ramm_core::obs::Task;

/// The system allocator, counted, so `ramm bench sim` can report the heap held per env.
#[global_allocator]
static ALLOCATOR: cap::Cap<std::alloc::System> = cap::Cap::new(std::alloc::System, usize::MAX);

/// Risk-aware mobile manipulation: host tools.
#[derive(Debug, Parser)]
#[command(name = "ramm", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run navigation episodes in the simulator at several β and print an outcome table.
    Run(run::Args),
    /// Replay the reference input through the shipped student's 30 Hz control loop, with faults.
    Replay(replay::Args),
    /// Benchmark the control step against this machine's single-core roofline.
    Bench(bench::Args),
    /// Write a weights blob and its manifest.
    Export(export::Args),
    /// Evaluate policies with the paper's protocol (instances × rollouts per β, bootstrap
    /// intervals, IQM, CVaR-20) and write a summary, the rollouts and figures.
    Eval(eval_cmd::Args),
    /// Draw success, failure rate and CVaR-20 of return against β from recorded evaluation
    /// summaries (teacher and student, several instance seeds, side by side).
    Figure(eval_cmd::FigureArgs),
    #[cfg(feature = "train")]
    /// Train a teacher (PPO or DPPO) in the simulator; needs the `train` feature.
    Train(train_cmd::Args),
    #[cfg(feature = "train")]
    /// Plot the return distribution a trained pick critic predicts along an episode at several
    /// β; needs the `train` feature.
    Critic(train_cmd::CriticArgs),
    #[cfg(feature = "train")]
    /// Redraw the curves of a training or distillation log; needs the `train` feature.
    Plot(train_cmd::PlotArgs),
    #[cfg(feature = "train")]
    /// Distil a trained teacher into the depth student (DAgger); needs the `train` feature.
    Distill(train_cmd::DistillArgs),
    /// Drive a real HSR-B over ROS 1 with the navigation student (β and the goal from ROS topics)
    Deploy(deploy::Args),
    /// The simulated HSR-B behind a ROS 1 façade, in real time (the robot side of `ramm deploy`)
    SimRos(sim_ros::Args),
    /// Replay a recorded `ramm deploy` session (a ROS bag) through the controller and compare
    /// its commands
    ReplayBag(session::Args),
    /// Send the simulator's depth frames to a controller's depth link over UDP (the camera
    /// node's side, for a controller on the bench)
    DepthSend(depth_send::Args),
    /// Without the `train` feature: `ramm train`, refused with how to build it.
    #[cfg(not(feature = "train"))]
    #[command(hide = true)]
    Train(NeedsTrain),
    /// Without the `train` feature: `ramm distill`, refused likewise.
    #[cfg(not(feature = "train"))]
    #[command(hide = true)]
    Distill(NeedsTrain),
    /// Without the `train` feature: `ramm critic`, refused likewise.
    #[cfg(not(feature = "train"))]
    #[command(hide = true)]
    Critic(NeedsTrain),
    /// Without the `train` feature: `ramm plot`, refused likewise.
    #[cfg(not(feature = "train"))]
    #[command(hide = true)]
    Plot(NeedsTrain),
}

/// The arguments of a trainer's command in a build without the `train` feature: anything, as
/// the command is refused before it reads them (other unknown commands keep clap's error and
/// its "did you mean" suggestion).
#[cfg(not(feature = "train"))]
#[derive(Debug, clap::Args)]
struct NeedsTrain {
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, hide = true)]
    _args: Vec<String>,
}

/// The refusal of trainer command `c` in a build without the `train` feature.
#[cfg(not(feature = "train"))]
fn needs_train(c: &str) -> anyhow::Result<()> {
    anyhow::bail!(
        "`ramm {c}` needs the `train` feature (libtorch); build it with \
         `. scripts/torch-env.sh && cargo run --release -p ramm --features train -- {c} …`"
    )
}

/// The source commit this program was built from (`-dirty` when the build's tracked files
/// differed from it; `unknown` outside a git checkout): the provenance of weights it writes.
/// Fixed at build time by `build.rs`, so a binary kept for a long run names its own source, not
/// the checkout's state when the run ends.
fn git_commit() -> String {
    env!("RAMM_BUILD_COMMIT").to_string()
}

/// The command line's task: `nav` or `pick` ([`Task::name`]), parsed into the core's task.
fn task_parser() -> impl clap::builder::TypedValueParser<Value = Task> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new([
        PossibleValue::new(Task::Navigation.name())
            .help("Reach a 3-D goal past static obstacles and a moving cylinder"),
        PossibleValue::new(Task::Pick.name())
            .help("Grasp a cube from a table and hold it at a goal"),
    ])
    .map(|s| Task::from_name(&s).expect("one of the possible values"))
}

/// `--algo`: the learning algorithm and the distortion of its advantage.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Algo {
    /// PPO with a scalar critic (no distortion).
    Ppo,
    /// Distributional PPO, risk-neutral.
    #[value(alias = "dppo")]
    DppoNeutral,
    /// Distributional PPO, the Wang distortion (β in [−1, 1]).
    DppoWang,
    /// Distributional PPO, the CVaR distortion (β in [0.01, 1]).
    DppoCvar,
}

#[cfg(feature = "train")]
impl Algo {
    /// Its command-line name (`dppo-wang`).
    fn name(self) -> String {
        use clap::ValueEnum;
        self.to_possible_value().map_or_else(String::new, |v| v.get_name().to_string())
    }

    /// The trainer's algorithm and the core's distortion of its advantage (PPO: neutral).
    fn risk(self) -> (ramm_train::config::Algorithm, ramm_core::risk::Distortion) {
        use ramm_core::risk::Distortion;
        use ramm_train::config::Algorithm;
        match self {
            Algo::Ppo => (Algorithm::Ppo, Distortion::Neutral),
            Algo::DppoNeutral => (Algorithm::Dppo, Distortion::Neutral),
            Algo::DppoWang => (Algorithm::Dppo, Distortion::Wang),
            Algo::DppoCvar => (Algorithm::Dppo, Distortion::Cvar),
        }
    }
}

/// `--profile`: `cpu` or `paper`, parsed into the core's size profile.
#[cfg(feature = "train")]
fn profile_parser() -> impl clap::builder::TypedValueParser<Value = ramm_core::arch::Profile> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    use ramm_core::arch::Profile;
    PossibleValuesParser::new([
        PossibleValue::new("cpu").help("Sized for two CPU cores (LSTM 128, 256 envs)"),
        PossibleValue::new("paper").help("The paper's sizes (LSTM 256, 4096 envs)"),
    ])
    .map(|s| if s == "paper" { Profile::Paper } else { Profile::Cpu })
}

/// A β on the command line: a finite number (negative ones written as they are, `-1`).
fn finite_beta(s: &str) -> Result<f32, String> {
    let b: f32 = s.trim().parse().map_err(|e| format!("β {s:?}: {e}"))?;
    if b.is_finite() { Ok(b) } else { Err(format!("β {s:?} is not a finite number")) }
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    #[cfg(feature = "train")]
    settle_openmp();
    match cli.command {
        Command::Run(a) => run::main(&a),
        Command::DepthSend(a) => depth_send::main(&a),
        Command::Replay(a) => replay::main(&a),
        Command::Bench(a) => bench::main(&a),
        Command::Export(a) => export::main(&a),
        Command::Eval(a) => eval_cmd::main(&a),
        Command::Figure(a) => eval_cmd::figure(&a),
        #[cfg(feature = "train")]
        Command::Train(a) => train_cmd::main(&a),
        #[cfg(feature = "train")]
        Command::Distill(a) => train_cmd::distill(&a),
        #[cfg(feature = "train")]
        Command::Critic(a) => train_cmd::critic(&a),
        #[cfg(feature = "train")]
        Command::Plot(a) => train_cmd::plot(&a),
        #[cfg(not(feature = "train"))]
        Command::Train(_) => needs_train("train"),
        #[cfg(not(feature = "train"))]
        Command::Distill(_) => needs_train("distill"),
        #[cfg(not(feature = "train"))]
        Command::Critic(_) => needs_train("critic"),
        #[cfg(not(feature = "train"))]
        Command::Plot(_) => needs_train("plot"),
        Command::Deploy(a) => deploy::main(&a),
        Command::SimRos(a) => sim_ros::main(&a),
        Command::ReplayBag(a) => session::main(&a),
    }
}

/// libtorch's OpenMP workers spin after every parallel operation before they sleep (libgomp's
/// default: 300 000 spins), and the trainer's own kernels (the fused convolutions, the quantile
/// loss, the simulator) run on rayon's workers between libtorch's operations: with as many
/// threads as cores, the spinning workers take the cores those kernels need. libgomp reads its
/// spin count only when it loads, before `main`, so the program runs itself again with a short
/// one (`GOMP_SPINCOUNT=10000`; measured in docs/BENCHMARKS.md, "Training"). A value already
/// in the environment is kept; `exec` keeps the process id.
#[cfg(feature = "train")]
fn settle_openmp() {
    use std::os::unix::process::CommandExt;
    if std::env::var_os("GOMP_SPINCOUNT").is_some() {
        return;
    }
    let Ok(exe) = std::env::current_exe() else { return };
    let err = std::process::Command::new(exe)
        .args(std::env::args_os().skip(1))
        .env("GOMP_SPINCOUNT", "10000")
        .exec();
    eprintln!("ramm: running without GOMP_SPINCOUNT (could not restart with it: {err})");
}
