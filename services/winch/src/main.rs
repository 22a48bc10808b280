//! `winch`: the front door of the winch stack.

mod diagnose_cmd;
mod paper;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "winch",
    version,
    about = "Force-controlled cable winches for real-time hybrid model testing"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Reproduce the paper's Tests 1-12 on the simulator and write a report.
    Paper {
        /// Output directory for report.md, paper.json and the figures.
        #[arg(long, default_value = "out/paper")]
        out: PathBuf,
        /// Short runs: a smoke test of every test and figure, not the paper's numbers.
        #[arg(long)]
        quick: bool,
        /// Seed of every simulated run.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Worker threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
    },
    /// Compare a recording with the simulation of a model and name the missing physics.
    Diagnose(diagnose_cmd::DiagnoseArgs),
    /// Prove the discrepancy tool on simulated recordings with concealed effects.
    DiagnoseBench(diagnose_cmd::BenchArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Paper {
            out,
            quick,
            seed,
            threads,
        } => paper::run(&out, quick, seed, threads),
        Command::Diagnose(args) => diagnose_cmd::run_diagnose(&args),
        Command::DiagnoseBench(args) => diagnose_cmd::run_bench(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("winch: {e}");
            ExitCode::FAILURE
        }
    }
}
