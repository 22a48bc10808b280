//! `winch export` and `winch log info`, and the result of a run.

use record::runlog;
use std::path::{Path, PathBuf};

/// Options of `winch export`.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// The run log.
    pub file: PathBuf,
    /// Directory for one CSV per winch (`winch<i>.csv`) and `platform.csv`; those of
    /// an earlier export there are removed first.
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
    let (rows, _) = runlog::read_rows(path).map_err(|e| e.to_string())?;
    Ok(runlog::summarize_rows(&rows))
}

/// Prints what a reader skipped, one line each, on standard error.
fn print_notes(notes: &[String]) {
    for n in notes {
        eprintln!("winch: note: {n}");
    }
}

/// Whether `name` is a file `winch export` writes (`winch<N>.csv`, `platform.csv`).
fn exported(name: &str) -> bool {
    name == "platform.csv"
        || name
            .strip_prefix("winch")
            .and_then(|n| n.strip_suffix(".csv"))
            .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
}

/// Writes `text` to `path` whole or not at all (a temporary file renamed).
fn write_whole(path: &Path, text: &str) -> Result<(), String> {
    let tmp = path.with_extension("csv.tmp");
    std::fs::write(&tmp, text)
        .and_then(|()| std::fs::rename(&tmp, path))
        .map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            format!("{}: cannot write: {e}", path.display())
        })
}

/// Writes one CSV per winch, and the floating body's motion when there is one: a
/// fresh set (the files of an earlier export in the directory, `winch<N>.csv` and
/// `platform.csv`, are removed first), each file written whole. What the log could not
/// supply is said on standard error: skipped segments, damaged frames, and per winch
/// the cycles without a row.
pub fn export(a: &ExportArgs) -> Result<(), String> {
    // every segment of the run, streamed: only the rows are kept
    let (log, notes) = runlog::read_rows(&a.file).map_err(|e| e.to_string())?;
    let winches = log.winches();
    if winches.is_empty() {
        return Err(format!("{}: no sensor samples to export", a.file.display()));
    }
    std::fs::create_dir_all(&a.csv)
        .map_err(|e| format!("{}: cannot create: {e}", a.csv.display()))?;
    let old =
        std::fs::read_dir(&a.csv).map_err(|e| format!("{}: cannot read: {e}", a.csv.display()))?;
    for e in old.filter_map(Result::ok) {
        if exported(&e.file_name().to_string_lossy()) {
            std::fs::remove_file(e.path())
                .map_err(|err| format!("{}: cannot remove: {err}", e.path().display()))?;
            println!("{}: removed (of an earlier export)", e.path().display());
        }
    }
    print_notes(&notes);
    let dt = log.dt();
    for w in winches {
        let rows = log.rows(w);
        let path = a.csv.join(format!("winch{w}.csv"));
        write_whole(&path, &runlog::csv(&rows))?;
        println!("{}: {} rows", path.display(), rows.len());
        let missing = log.missing(w);
        if !missing.is_empty() {
            let n: u64 = missing.iter().map(|(a, b)| b - a + 1).sum();
            let secs = dt.map_or(String::new(), |dt| format!(", {:.3} s", n as f64 * dt));
            let ranges: Vec<String> = missing
                .iter()
                .take(5)
                .map(|(a, b)| format!("{a}..={b}"))
                .collect();
            let more = match missing.len() {
                0..=5 => String::new(),
                m => format!(" and {} more ranges", m - 5),
            };
            eprintln!(
                "winch: note: {}: no row for {n} cycle{}{secs} (the log has no sensor sample of winch {w} there): cycles {}{more}",
                path.display(),
                if n == 1 { "" } else { "s" },
                ranges.join(", ")
            );
        }
    }
    if let Some(text) = log.motion_csv() {
        let path = a.csv.join("platform.csv");
        write_whole(&path, &text)?;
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
            if from > to {
                return Err(format!(
                    "log dump: --from {from} is after --to {to}: no cycle is in between"
                ));
            }
            let (log, _) = runlog::read_run(file).map_err(|e| e.to_string())?;
            print_notes(&log.notes);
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
