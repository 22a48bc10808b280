//! `winch`: the front door of the winch stack.

mod bench;
mod chaos;
mod clean;
mod diagnose_cmd;
mod logfile;
mod paper;
mod replay;
mod status;
mod swap;
mod up;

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
    /// Run a deployment (processes under the supervisor) and print its result.
    Up(up::UpArgs),
    /// Run a deployment in realtime while killing its processes; check it keeps its
    /// promises.
    Chaos(chaos::ChaosArgs),
    /// Stop and remove what runs whose `winch` died left: processes, shared memory,
    /// run directories.
    Clean(clean::CleanArgs),
    /// What the supervisor of a running deployment says about its processes.
    Status(status::StatusArgs),
    /// Start a new generation of a running process beside it and hand over
    /// (`estimator --winch N`).
    Swap(swap::SwapArgs),
    /// The status, redrawn live in the terminal.
    Top(status::TopArgs),
    /// Re-run a log's estimator and controller inputs through real processes and
    /// compare their outputs bit for bit.
    Replay(replay::ReplayArgs),
    /// Write one CSV per winch from a run log.
    Export(logfile::ExportArgs),
    /// Inspect run logs.
    Log {
        #[command(subcommand)]
        command: logfile::LogCommand,
    },
    /// Compare a recording with the simulation of a model and name the missing physics.
    Diagnose(diagnose_cmd::DiagnoseArgs),
    /// Prove the discrepancy tool on simulated recordings with concealed effects.
    DiagnoseBench(diagnose_cmd::BenchArgs),
    /// Benchmarks of the stack on this machine.
    Bench {
        #[command(subcommand)]
        command: bench::BenchCommand,
    },
}

fn main() -> ExitCode {
    // a closed pipe (`winch log info x | head`) ends the program quietly, as it does
    // every Unix tool, instead of a panic in println!
    // SAFETY: restoring the default disposition of one signal before any thread starts
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Paper {
            out,
            quick,
            seed,
            threads,
        } => paper::run(&out, quick, seed, threads),
        Command::Up(args) => up::run(&args),
        Command::Replay(args) => replay::run(&args),
        Command::Chaos(args) => chaos::run(&args),
        Command::Clean(args) => clean::run(&args),
        Command::Status(args) => status::status(&args),
        Command::Swap(args) => swap::run(&args),
        Command::Top(args) => status::top(&args),
        Command::Export(args) => logfile::export(&args),
        Command::Log { command } => logfile::log(&command),
        Command::Diagnose(args) => diagnose_cmd::run_diagnose(&args),
        Command::DiagnoseBench(args) => diagnose_cmd::run_bench(&args),
        Command::Bench { command } => bench::run(&command),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("winch: {e}");
            ExitCode::FAILURE
        }
    }
}
