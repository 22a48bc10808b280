//! The report a person reads: `report.md` and SVG figures.

use crate::model::ModelFile;
use crate::search::Diagnosis;
use plot::{Figure, Panel};
use std::fmt::Write;
use std::path::Path;

/// Every `k`-th value, about `n` of them.
fn thin(x: &[f64], n: usize) -> Vec<f64> {
    let k = (x.len() / n.max(1)).max(1);
    x.iter().step_by(k).copied().collect()
}

/// Writes `report.md` and its figures into `dir`.
pub fn write(d: &Diagnosis, model: &ModelFile, dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let s = &d.series;
    let n_line = 20_000;
    let t = thin(&s.t, n_line);
    let before: Vec<f64> = s.f.iter().zip(&s.f_nominal).map(|(a, b)| a - b).collect();
    let after: Vec<f64> = s.f.iter().zip(&s.f_corrected).map(|(a, b)| a - b).collect();

    Figure::new("Force: measured, given model, corrected model")
        .panel(
            Panel::new("force", "time [s]", "f [N]")
                .line("measured", &t, &thin(&s.f, n_line))
                .line("given model", &t, &thin(&s.f_nominal, n_line))
                .line("corrected model", &t, &thin(&s.f_corrected, n_line)),
        )
        .save_svg(&dir.join("force.svg"))?;

    let mut p = Panel::new(
        "force residual (shaded: flagged windows of the given model)",
        "time [s]",
        "f − model [N]",
    )
    .line("given model", &t, &thin(&before, n_line))
    .line("corrected model", &t, &thin(&after, n_line));
    for w in &d.flagged_windows {
        p = p.span(w[0], w[1]);
    }
    Figure::new("Residual over time")
        .panel(p)
        .save_svg(&dir.join("residual_time.svg"))?;

    let names = [
        "θw [rad]",
        "θ̇w [rad/s]",
        "θ̈w [rad/s²]",
        "deflection θ̃ [rad]",
    ];
    let mut fig = Figure::new("Residual against the state, before and after");
    for (name, x) in names.iter().zip(&s.state) {
        let xs = thin(x, 4000);
        fig = fig.panel(
            Panel::new(&format!("residual vs {name}"), name, "f − model [N]")
                .points("given model", &xs, &thin(&before, 4000))
                .points("corrected model", &xs, &thin(&after, 4000)),
        );
    }
    fig.save_svg(&dir.join("residual_state.svg"))?;

    let mut fig = Figure::new("Profiles of delay-like parameters");
    for pr in &d.profiles {
        fig = fig.panel(
            Panel::new(
                &format!("{}: {}", pr.id, pr.param),
                &pr.param,
                "stage residual RMS",
            )
            .line("profile", &pr.x, &pr.rms),
        );
    }
    fig.save_svg(&dir.join("profiles.svg"))?;

    let mut md = String::new();
    let _ = writeln!(md, "# Discrepancy report\n\n{}\n", d.summary);
    let _ = writeln!(
        md,
        "{} rows over {:.1} s. Force residual RMS: **{:.5} N** with the given model, **{:.5} N** with the corrected model (re-simulated). Servo stage θc→θs residual RMS: {:.3e} rad → {:.3e} rad.\n",
        d.rows, d.duration, d.rms_before, d.rms_after, d.servo_rms_before, d.servo_rms_after
    );
    let _ = writeln!(md, "The command column was read as: {}.\n", d.servo_hold);
    let _ = writeln!(md, "## Named effects\n");
    if d.effects.is_empty() {
        let _ = writeln!(
            md,
            "None above the noise. The smallest effect this recording could have revealed: {:.5} N RMS in the force ({:.2}× the residual RMS); a servo delay change of {:.2} ms.\n",
            d.detection_limit.rms_force,
            d.detection_limit.relative_to_noise,
            1e3 * d.detection_limit.servo_delay
        );
    } else {
        let _ = writeln!(md, "| effect | stage | parameters [95 % interval] | residual RMS reduction | term RMS | where |\n|---|---|---|---|---|---|");
        for e in &d.effects {
            let ps: Vec<String> = e
                .params
                .iter()
                .map(|(k, v)| match e.ci.get(k) {
                    Some([lo, hi]) => format!("{k} = {v:.4e} [{lo:.4e}, {hi:.4e}]"),
                    None => format!("{k} = {v:.4e}"),
                })
                .collect();
            let ws: Vec<String> = e
                .windows
                .iter()
                .map(|w| format!("{:.1}–{:.1} s", w[0], w[1]))
                .collect();
            let _ = writeln!(
                md,
                "| `{}` | {} | {} | {:.1} % | {:.3e} | {}; {} |",
                e.id,
                e.stage,
                ps.join("<br>"),
                100.0 * e.rms_reduction,
                e.rms_contribution,
                ws.join(", "),
                e.state_region
            );
        }
        let _ = writeln!(md);
        for e in &d.effects {
            let _ = writeln!(md, "- {}", e.sentence);
        }
        let _ = writeln!(md);
    }
    if !d.confounded.is_empty() {
        let _ = writeln!(md, "## Pairs this recording cannot tell apart\n");
        for c in &d.confounded {
            let _ = writeln!(
                md,
                "- `{}` or `{}` (correlation {:.2}): {}",
                c.named, c.alternative, c.correlation, c.experiment
            );
        }
        let _ = writeln!(md);
    }
    let _ = writeln!(md, "## Candidates tested and rejected\n");
    for r in &d.rejected {
        let _ = writeln!(md, "- `{}`: {}", r.id, r.reason);
    }
    let _ = writeln!(md, "\n## Figures\n\n![force](force.svg)\n\n![residual over time](residual_time.svg)\n\n![residual against the state](residual_state.svg)\n\n![profiles](profiles.svg)\n");
    let _ = writeln!(
        md,
        "## Models\n\nGiven:\n\n```toml\n{}```\n\nCorrected (`--write-model`):\n\n```toml\n{}```",
        model.to_toml(),
        d.corrected.to_toml()
    );
    std::fs::write(dir.join("report.md"), md)
}
