//! `winch diagnose` and `winch diagnose-bench` (issue 5): file handling and printing
//! only; the method is the `diagnose` crate.

use clap::Args;
use diagnose::bench::{self, BenchConfig};
use diagnose::{Diagnosis, ModelFile, Options, Recording};
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `winch diagnose`.
#[derive(Args)]
pub struct DiagnoseArgs {
    /// The recording: a CSV with header t,theta_c,theta_s,theta_w,f,f_c (extra columns
    /// ignored), or with --winch a run log.
    pub recording: PathBuf,
    /// The simulation's model of the winch (TOML: [actuator], [effects.<id>], [sensor]).
    #[arg(long)]
    pub model: PathBuf,
    /// Write report.md and its figures here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the findings as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write the corrected model (same form as --model) here.
    #[arg(long)]
    pub write_model: Option<PathBuf>,
    /// RECORDING is a run log of ours (it starts with `WINCHLOG`): take this winch's cycles.
    #[arg(long)]
    pub winch: Option<u8>,
    /// Seed of decoys and bootstrap.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Arguments of `winch diagnose-bench`.
#[derive(Args)]
pub struct BenchArgs {
    /// Seeds per effect, size and variant.
    #[arg(long, default_value_t = 10)]
    pub seeds: u64,
    /// Null recordings (model right) per null variant.
    #[arg(long, default_value_t = 40)]
    pub null_seeds: u64,
    /// Duration of each simulated recording [s].
    #[arg(long, default_value_t = 60.0)]
    pub duration: f64,
    /// Worker threads.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Only the plain variant and white-noise nulls.
    #[arg(long)]
    pub no_variants: bool,
    /// Run the speed benchmark instead: diagnose a CSV of this many rows at 1 kHz
    /// (3 600 000 = one hour), median of 3 runs and the peak memory.
    #[arg(long)]
    pub speed: Option<usize>,
    /// Also write the table here (markdown).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// A progress bar on stderr that appears once a run has taken a second.
pub struct Progress {
    start: Instant,
    shown: bool,
    quiet: bool,
    label: &'static str,
}

impl Progress {
    /// A bar labelled `label`.
    pub fn new(label: &'static str, quiet: bool) -> Self {
        Progress {
            start: Instant::now(),
            shown: false,
            quiet,
            label,
        }
    }

    /// Updates to `frac` done.
    pub fn update(&mut self, frac: f64) {
        if self.quiet || (self.start.elapsed().as_secs_f64() < 1.0 && !self.shown) {
            return;
        }
        self.shown = true;
        let w = 30;
        let k = ((frac.clamp(0.0, 1.0)) * w as f64).round() as usize;
        eprint!(
            "\r{} [{}{}] {:3.0} % {:.1} s",
            self.label,
            "#".repeat(k),
            ".".repeat(w - k),
            100.0 * frac,
            self.start.elapsed().as_secs_f64()
        );
        let _ = std::io::stderr().flush();
    }

    /// Ends the bar's line.
    pub fn finish(&mut self) {
        if self.shown {
            eprintln!();
        }
    }
}

/// Runs `winch diagnose`.
pub fn run_diagnose(args: &DiagnoseArgs) -> Result<(), String> {
    let model = ModelFile::read(&args.model).map_err(|e| e.to_string())?;
    let mut bar = Progress::new("diagnose", args.quiet);
    bar.update(0.0);
    let name = args.recording.display().to_string();
    let rec = match (args.winch, is_run_log(&args.recording)?) {
        (None, false) => Recording::read_csv(&args.recording).map_err(|e| e.to_string())?,
        (Some(w), true) => from_run_log(&args.recording, w)?,
        (None, true) => {
            let winches = record::runlog::read(&args.recording)
                .map(|log| format!("winches {:?}", log.winches()))
                .unwrap_or_else(|e| format!("which does not read: {e}"));
            return Err(format!(
                "{name}: this is a run log ({winches}), not a CSV: give --winch N to diagnose one winch of it"
            ));
        }
        (Some(w), false) => {
            return Err(format!(
                "{name}: --winch {w} reads a run log, and this file is not one (it does not start with {:?}); for a CSV leave out --winch",
                String::from_utf8_lossy(record::MAGIC)
            ))
        }
    };
    let opts = Options {
        seed: args.seed,
        ..Options::default()
    };
    let d = diagnose::diagnose(&rec, &model, &opts, &mut |f| bar.update(0.1 + 0.85 * f));
    if let Err(e) = d.check() {
        bar.finish();
        return Err(format!("{name}: {e}"));
    }
    if let Some(dir) = &args.out {
        diagnose::report::write(&d, &model, dir)
            .map_err(|e| format!("{}: cannot write the report: {e}", dir.display()))?;
    }
    bar.update(1.0);
    bar.finish();
    if let Some(p) = &args.json {
        let s = serde_json::to_string_pretty(&d).map_err(|e| e.to_string())?;
        std::fs::write(p, s + "\n").map_err(|e| format!("{}: cannot write: {e}", p.display()))?;
    }
    if let Some(p) = &args.write_model {
        std::fs::write(p, d.corrected.to_toml())
            .map_err(|e| format!("{}: cannot write: {e}", p.display()))?;
    }
    print!("{}", text(&d));
    Ok(())
}

/// Whether the file at `path` is a run log of ours: it starts with the log's magic
/// bytes (whatever its name).
fn is_run_log(path: &std::path::Path) -> Result<bool, String> {
    use std::io::Read;
    let mut head = Vec::with_capacity(record::MAGIC.len());
    std::fs::File::open(path)
        .and_then(|f| f.take(record::MAGIC.len() as u64).read_to_end(&mut head))
        .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    Ok(head == record::MAGIC)
}

/// One winch of a run log as a recording. A cycle without a logged command holds
/// the previous one (the servo keeps its last command); the target force is not used
/// by the method and is held likewise.
fn from_run_log(path: &std::path::Path, w: u8) -> Result<Recording, String> {
    let name = path.display().to_string();
    // every segment of the run (a logger restart starts a new one)
    let (log, _) = record::runlog::read_run(path).map_err(|e| e.to_string())?;
    let winches = log.winches();
    if !winches.contains(&w) {
        return Err(format!(
            "{name}: --winch {w}: the log has winches {winches:?}"
        ));
    }
    // the method needs evenly spaced rows: the longest stretch without a missing
    // cycle (an outage of the logger, damaged frames), said when it is not all
    let all = log.rows(w);
    let stretch = longest_stretch(&all);
    if stretch.len() < all.len() {
        let (a, b) = (stretch[0].stamp, stretch[stretch.len() - 1].stamp);
        eprintln!(
            "winch: note: {name}: winch {w} has rows missing (a logger outage or damaged frames); diagnosing its longest stretch without a gap, cycles {a}..={b} ({} of {} rows)",
            stretch.len(),
            all.len()
        );
    }
    let mut rows = Vec::new();
    let (mut th_c, mut f_c) = (f64::NAN, f64::NAN);
    for r in stretch {
        if r.theta_c.is_finite() {
            th_c = r.theta_c;
        } else if !th_c.is_finite() {
            th_c = r.theta_s;
        }
        if r.f_c.is_finite() {
            f_c = r.f_c;
        } else if !f_c.is_finite() {
            f_c = r.f;
        }
        rows.push((
            [r.t, th_c, r.theta_s, r.theta_w, r.f, f_c],
            format!("winch {w} cycle {}", r.stamp),
        ));
    }
    Recording::from_rows(&rows, &name).map_err(|e| e.to_string())
}

/// The longest run of rows with consecutive cycles.
fn longest_stretch(rows: &[record::runlog::Row]) -> &[record::runlog::Row] {
    let (mut best, mut start) = (0..0, 0);
    for i in 1..=rows.len() {
        if i == rows.len() || rows[i].stamp != rows[i - 1].stamp + 1 {
            if i - start > best.len() {
                best = start..i;
            }
            start = i;
        }
    }
    &rows[best]
}

/// The console summary.
fn text(d: &Diagnosis) -> String {
    let mut s = format!(
        "{} rows, {:.1} s. Force residual RMS: given model {:.5} N, corrected model {:.5} N. Servo stage residual RMS: {:.3e} rad → {:.3e} rad.\n",
        d.rows, d.duration, d.rms_before, d.rms_after, d.servo_rms_before, d.servo_rms_after
    );
    if d.effects.is_empty() {
        s.push_str(&format!(
            "No effect above the noise. Smallest detectable effect: {:.5} N RMS in the force ({:.2}× the residual); servo delay change {:.2} ms.\n",
            d.detection_limit.rms_force,
            d.detection_limit.relative_to_noise,
            1e3 * d.detection_limit.servo_delay
        ));
    }
    for e in &d.effects {
        let ps: Vec<String> = e
            .params
            .iter()
            .map(|(k, v)| match e.ci.get(k) {
                Some([lo, hi]) => format!("{k} = {v:.5e} [{lo:.5e}, {hi:.5e}]"),
                None => format!("{k} = {v:.5e}"),
            })
            .collect();
        s.push_str(&format!(
            "  {} ({} stage): {}; residual −{:.1} %\n    {}\n",
            e.id,
            e.stage,
            ps.join(", "),
            100.0 * e.rms_reduction,
            e.sentence
        ));
    }
    for c in &d.confounded {
        s.push_str(&format!(
            "  cannot tell {} from {} on this recording (correlation {:.2}): {}\n",
            c.named, c.alternative, c.correlation, c.experiment
        ));
    }
    s
}

/// Runs `winch diagnose-bench`.
pub fn run_bench(args: &BenchArgs) -> Result<(), String> {
    if let Some(rows) = args.speed {
        let r = bench::speed(rows, 3, &mut |msg| eprintln!("{msg}")).map_err(|e| e.to_string())?;
        println!("{}", r.text());
        return Ok(());
    }
    let cfg = BenchConfig {
        seeds: args.seeds,
        null_seeds: args.null_seeds,
        duration: args.duration,
        threads: args.threads,
        variants: !args.no_variants,
        ..BenchConfig::default()
    };
    if !(cfg.duration.is_finite() && cfg.duration >= 10.0) {
        return Err(format!("--duration {}: need at least 10 s", cfg.duration));
    }
    let t0 = Instant::now();
    let cal = bench::calibrate(cfg.duration);
    let bar = std::sync::Mutex::new(Progress::new("bench", false));
    let outcomes = bench::run_all(&cfg, &cal, &Options::default(), &|k, n| {
        if let Ok(mut b) = bar.lock() {
            b.update(k as f64 / n as f64);
        }
    });
    if let Ok(mut b) = bar.lock() {
        b.finish();
    }
    let rows = bench::table(&outcomes);
    let mut s = bench::format_table(&rows, &cal);
    s.push_str(&bench::verdict(&rows));
    s.push_str(&format!(
        "\n{} recordings of {:.0} s, {} threads, {:.0} s wall\n",
        outcomes.len(),
        cfg.duration,
        cfg.threads,
        t0.elapsed().as_secs_f64()
    ));
    print!("{s}");
    if let Some(p) = &args.out {
        std::fs::write(p, &s).map_err(|e| format!("{}: cannot write: {e}", p.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use diagnose::bench::{base_scenario, nominal_model, per_cycle_recording};
    use msgs::{DriveState, ForceCmd, LogEntry, Sensor, Tick};

    /// A run log of ours with two winches, written with the `record` crate's writer as
    /// the logger does: winch 0 the paper's rig as modelled, winch 1 with a drive 5 ms
    /// (one cycle) slower than the model.
    fn two_winch_log(path: &std::path::Path) -> [Recording; 2] {
        let recs = [0.0, 0.005].map(|extra| {
            let mut s = base_scenario(30.0, 3);
            if extra > 0.0 {
                s.actuator.effects.servo_delay = Some(physics::effects::ServoDelay {
                    tau: s.actuator.actuator.tau_cs + extra,
                });
            }
            let run = sim::run(&s).expect("the bench scenario runs");
            per_cycle_recording(&s, &run)
        });
        let header = record::LogHeader::new("", "two", 3, record::MODE_LOCKSTEP);
        let mut w = record::LogWriter::create(path, &header).expect("log file");
        for k in 0..recs[0].len() {
            let stamp = k as u64;
            w.append(&LogEntry::Tick(Tick {
                stamp,
                t: recs[0].t[k],
                release_ns: 0,
                last: (k + 1 == recs[0].len()) as u8,
                _pad: [0; 7],
            }))
            .expect("append");
            for (i, r) in recs.iter().enumerate() {
                let i = i as u8;
                w.append(&LogEntry::Sensor(
                    i,
                    Sensor {
                        stamp,
                        theta_w: r.theta_w[k],
                        theta_s: r.theta_s[k],
                        f: r.f[k],
                        valid: 1,
                        ..Sensor::default()
                    },
                ))
                .expect("append");
                w.append(&LogEntry::ForceCmd(
                    i,
                    ForceCmd {
                        stamp,
                        f_c: r.f_c[k],
                        f_c_at_sample: r.f_c[k],
                        ..ForceCmd::default()
                    },
                ))
                .expect("append");
                w.append(&LogEntry::ServoState(
                    i,
                    DriveState {
                        stamp,
                        theta_actual: r.theta_s[k],
                        theta_target: r.theta_c[k],
                    },
                ))
                .expect("append");
            }
        }
        w.flush().expect("flush");
        recs
    }

    #[test]
    fn a_run_log_is_read_for_the_chosen_winch_and_diagnosed() {
        let dir = std::env::temp_dir().join(format!("diagnose-runlog-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("two.wlog");
        let recs = two_winch_log(&path);
        for w in [0u8, 1] {
            let rec = from_run_log(&path, w).expect("the log reads");
            assert_eq!(rec, recs[w as usize], "winch {w}");
        }
        let opts = Options::default();
        let d0 = diagnose::diagnose(
            &from_run_log(&path, 0).unwrap(),
            &nominal_model(),
            &opts,
            &mut |_| {},
        );
        assert!(
            d0.effects.iter().all(|e| e.id != "servo_delay"),
            "{:?}",
            d0.effects
        );
        let d1 = diagnose::diagnose(
            &from_run_log(&path, 1).unwrap(),
            &nominal_model(),
            &opts,
            &mut |_| {},
        );
        let f = d1
            .effects
            .iter()
            .find(|e| e.id == "servo_delay")
            .unwrap_or_else(|| panic!("winch 1's slow drive: {:?}", d1.rejected));
        let [lo, hi] = f.ci["tau"];
        assert!(lo < 0.0112 && 0.0112 <= hi, "{lo} {hi}");
        let e = from_run_log(&path, 2).unwrap_err();
        assert!(
            e.contains("--winch 2") && e.contains("[0, 1]") && !e.contains('\n'),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_longest_stretch_without_a_gap_is_diagnosed() {
        let row = |stamp| record::runlog::Row {
            stamp,
            t: stamp as f64,
            theta_c: 0.0,
            theta_s: 0.0,
            theta_w: 0.0,
            f: 0.0,
            f_c: 0.0,
        };
        let rows: Vec<_> = [0, 1, 2, 5, 6, 7, 8, 10].into_iter().map(row).collect();
        let s = longest_stretch(&rows);
        assert_eq!(
            s.iter().map(|r| r.stamp).collect::<Vec<_>>(),
            vec![5, 6, 7, 8]
        );
        assert!(longest_stretch(&[]).is_empty());
        assert_eq!(longest_stretch(&rows[..3]).len(), 3);
    }
}
