//! `ramm`: the command-line program of ramm's host side.
//!
//! ```text
//! ramm run        run the shipped student through the 30 Hz control loop on the reference input
//! ramm bench      time the control step and compare it with this machine's roofline
//! ramm export     write a weights blob + manifest (today: the deterministic untrained blob)
//! ```

mod bench;
mod export;
mod run;

// The library (simulator) is `ramm_sim_host`; the command modules live beside this file.

use clap::{Parser, Subcommand};

/// Risk-aware mobile manipulation: host tools.
#[derive(Debug, Parser)]
#[command(name = "ramm", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the shipped navigation student through the control loop on the reference input
    /// sequence at several β and print what it commands.
    Run(run::Args),
    /// Benchmark the control step against this machine's single-core roofline.
    Bench(bench::Args),
    /// Write a weights blob and its manifest.
    Export(export::Args),
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Run(a) => run::main(&a),
        Command::Bench(a) => bench::main(&a),
        Command::Export(a) => export::main(&a),
    }
}
