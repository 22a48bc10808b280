//! `winch paper`: the reproduction report.

use sim::paper::{run_all, PaperOptions, PaperResults};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

/// Runs the reproduction and writes `report.md`, `paper.json` and the figures to `out`.
pub fn run(out: &Path, quick: bool, seed: u64, threads: usize) -> Result<(), String> {
    std::fs::create_dir_all(out)
        .map_err(|e| format!("cannot create output directory {}: {e}", out.display()))?;
    let opts = PaperOptions {
        quick,
        seed,
        threads: threads.max(1),
    };
    let started = Instant::now();
    let shown: Mutex<BTreeMap<String, u32>> = Mutex::new(BTreeMap::new());
    let progress = |name: &str, frac: f64| {
        let tenth = (frac * 10.0).floor() as u32;
        let mut s = shown.lock().unwrap_or_else(|e| e.into_inner());
        let last = s.entry(name.to_string()).or_insert(u32::MAX);
        if *last != tenth {
            *last = tenth;
            let mut err = std::io::stderr().lock();
            let _ = writeln!(
                err,
                "[{:6.1} s] {name:<22} {:>3} %",
                started.elapsed().as_secs_f64(),
                tenth * 10
            );
        }
    };
    let mut results = run_all(&opts, &progress).map_err(|e| format!("simulation failed: {e}"))?;
    results.numbers.runtime_s = started.elapsed().as_secs_f64();
    write_outputs(out, &results)?;
    let passed = results.checks.iter().filter(|c| c.pass).count();
    println!(
        "paper reproduction: {passed} of {} checks hold, {:.1} s; report: {}",
        results.checks.len(),
        results.numbers.runtime_s,
        out.join("report.md").display()
    );
    Ok(())
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))
}

fn write_outputs(out: &Path, r: &PaperResults) -> Result<(), String> {
    let json = serde_json::to_string_pretty(&r.numbers)
        .map_err(|e| format!("cannot encode paper.json: {e}"))?;
    write(&out.join("paper.json"), &json)?;
    let mut md = String::new();
    let n = &r.numbers;
    let _ = writeln!(
        md,
        "# The paper's experiments, reproduced on the simulator\n"
    );
    let _ = writeln!(
        md,
        "Tests 1-12 of the paper (Table 1) run on our simulator of the rig: the actuator model of section II with every effect the paper names, the 1-DOF mass-spring in Configurations 1 and 2, the 1200 Hz DAQ with a 200 Hz anti-aliasing filter, quantised encoders and the control cycle of Figure 10. Seed {}, {} runs, {:.1} s wall time. The numbers are in `paper.json`.\n",
        n.seed,
        if n.quick { "quick (shortened; not the paper's claims)" } else { "full-length" },
        n.runtime_s
    );
    if n.quick {
        let _ = writeln!(md, "> Quick mode: every run is shortened, so most checks below are not expected to hold.\n");
    }
    let _ = writeln!(md, "## What the reproduction must show\n");
    let _ = writeln!(
        md,
        "| claim | measured | holds | why not |\n|---|---|---|---|"
    );
    for c in &r.checks {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} |",
            c.claim,
            c.measured,
            if c.pass { "yes" } else { "**no**" },
            c.note
        );
    }
    let t3 = &n.table3;
    let _ = writeln!(md, "\n## Table 3: identified delays (T_d = 5 ms)\n");
    let _ = writeln!(
        md,
        "| | τ̂_ws (18) | τ̃_ws (19) | τ̂_wc | τ̂_cs |\n|---|---|---|---|---|"
    );
    let _ = writeln!(md, "| paper | 13.5 ms | 17.5 ms | 7.3 ms | 6.2 ms |");
    let _ = writeln!(
        md,
        "| ours | {:.2} ms | {:.2} ms | {:.2} ms | {:.2} ms |",
        t3.tau_ws_ms_eq18, t3.tau_ws_ms_eq19, t3.tau_wc_ms, t3.tau_cs_ms
    );
    let _ = writeln!(
        md,
        "| simulator truth | {:.2} ms | {:.2} ms | {:.2} ms | {:.2} ms |",
        t3.truth_ms[0], t3.truth_ms[1], t3.truth_ms[2], t3.truth_ms[3]
    );
    let _ = writeln!(md, "\nThe paper prints both τ_ws columns with the same symbol; 13.5 ms = τ̂_wc + τ̂_cs is the (18) value, and (19) is the larger one, since it also carries the sampling delay τ_w0 and the damping c_w,r/k_θ,r (our truth for (19) is the signal delay plus c_w,r/k_θ,r). (19) is computed with y = f̃ − β_sgn·sgn(θ̇w), β_sgn from Test 3.\n");
    let (a, b) = (&n.table4, &n.table4_truth);
    let _ = writeln!(md, "## Table 4: model identified on Test 6\n");
    let _ = writeln!(
        md,
        "| | β_0 | β_sin | β_cos | β_sgn | β_θ̇w | β_θ̈w |\n|---|---|---|---|---|---|---|"
    );
    let _ = writeln!(
        md,
        "| paper | 0.002 | -0.02 | -0.1 | -0.03 | -0.1 | -0.006 |"
    );
    let row = |t: &sim::paper::Table4| {
        format!(
            "{:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.5}",
            t.beta_0, t.beta_sin, t.beta_cos, t.beta_sgn, t.beta_dtheta, t.beta_ddtheta
        )
    };
    let _ = writeln!(md, "| ours | {} |", row(a));
    let _ = writeln!(md, "| simulator truth | {} |", row(b));
    let _ = writeln!(
        md,
        "| ours, plant without spring creep | {} |",
        row(&n.table4_no_creep)
    );
    let _ = writeln!(md, "\nThe truth of β_θ̇w and β_θ̈w follows from the simulator's delay τ and the load cell filter delay τ_aa: f̃ ≈ k(θw(t−τ) − θw(t)) − c_w θ̇w − I θ̈w, so β_θ̇w = −(kτ + c_w) and β_θ̈w = −I + kτ²/2 + (kτ + c_w)τ_aa. β_0 is tiny by construction (no sensor bias), so it is not checked.\n");
    let _ = writeln!(md, "## Figures\n");
    for (i, f) in r.figures.iter().enumerate() {
        let file = format!("fig{}_{}.svg", f.number, i);
        f.figure
            .save_svg(&out.join(&file))
            .map_err(|e| format!("cannot write {}: {e}", out.join(&file).display()))?;
        let _ = writeln!(md, "### Figure {} — {}\n", f.number, f.title);
        let _ = writeln!(md, "**Paper:** {}\n", f.paper);
        let _ = writeln!(md, "**Ours:** {}\n", f.ours);
        let _ = writeln!(md, "![Figure {}]({file})\n", f.number);
    }
    write(&out.join("report.md"), &md)
}
