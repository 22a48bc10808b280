//! `winch diagnose` and `winch diagnose-bench` (issue 5; being written).

use clap::Args;
use std::path::PathBuf;

/// Arguments of `winch diagnose`.
#[derive(Args)]
pub struct DiagnoseArgs {
    /// The recording: a CSV with header t,theta_c,theta_s,theta_w,f,f_c.
    pub recording: PathBuf,
    /// The simulation's model of the winch (TOML).
    #[arg(long)]
    pub model: PathBuf,
}

/// Arguments of `winch diagnose-bench`.
#[derive(Args)]
pub struct BenchArgs {}

/// Runs `winch diagnose`.
pub fn run_diagnose(args: &DiagnoseArgs) -> Result<(), String> {
    Err(format!(
        "diagnose is not built yet (recording {}, model {})",
        args.recording.display(),
        args.model.display()
    ))
}

/// Runs `winch diagnose-bench`.
pub fn run_bench(_args: &BenchArgs) -> Result<(), String> {
    Err("diagnose-bench is not built yet".into())
}
