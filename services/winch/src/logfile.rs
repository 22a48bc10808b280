//! `winch export` and `winch log info`, and the result of a run.

use record::runlog;
use std::path::{Path, PathBuf};

/// Options of `winch export`.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// The run log.
    pub file: PathBuf,
    /// Directory for one CSV per winch (`winch<i>.csv`).
    #[arg(long)]
    pub csv: PathBuf,
}

/// `winch log …`.
#[derive(clap::Subcommand)]
pub enum LogCommand {
    /// What a log holds: deployment, services, topics, cycles, time span, gaps, damage.
    Info {
        /// The run log.
        file: PathBuf,
    },
    /// Every entry of cycles FROM..=TO, one per line (all segments of the run).
    Dump {
        /// The run log.
        file: PathBuf,
        /// First cycle.
        #[arg(long, default_value_t = 0)]
        from: u64,
        /// Last cycle.
        #[arg(long, default_value_t = u64::MAX)]
        to: u64,
    },
}

/// The result figures of a run: every segment of its log.
pub fn summarize(path: &Path) -> Result<runlog::RunSummary, String> {
    // streamed: only the rows are kept, not the entries
    let rows = runlog::read_rows(path).map_err(|e| e.to_string())?;
    Ok(runlog::summarize_rows(&rows))
}

/// Writes one CSV per winch, and the floating body's motion when there is one.
pub fn export(a: &ExportArgs) -> Result<(), String> {
    // every segment of the run, streamed: only the rows are kept
    let log = runlog::read_rows(&a.file).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(&a.csv)
        .map_err(|e| format!("{}: cannot create: {e}", a.csv.display()))?;
    let winches = log.winches();
    if winches.is_empty() {
        return Err(format!("{}: no sensor samples to export", a.file.display()));
    }
    for w in winches {
        let rows = log.rows(w);
        let path = a.csv.join(format!("winch{w}.csv"));
        std::fs::write(&path, runlog::csv(&rows))
            .map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
        println!("{}: {} rows", path.display(), rows.len());
    }
    if let Some(text) = log.motion_csv() {
        let path = a.csv.join("platform.csv");
        std::fs::write(&path, &text)
            .map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
        println!("{}: {} rows", path.display(), text.lines().count() - 1);
    }
    Ok(())
}

/// `winch log info`.
pub fn log(c: &LogCommand) -> Result<(), String> {
    match c {
        LogCommand::Info { file } => {
            // streamed: a long run's log is summarised without holding its entries
            print!("{}", runlog::info_file(file).map_err(|e| e.to_string())?);
            Ok(())
        }
        LogCommand::Dump { file, from, to } => {
            let (log, _) = runlog::read_run(file).map_err(|e| e.to_string())?;
            for e in log
                .entries
                .iter()
                .filter(|e| (*from..=*to).contains(&e.stamp()))
            {
                println!("{e:?}");
            }
            Ok(())
        }
    }
}
