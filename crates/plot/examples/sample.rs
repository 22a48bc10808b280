//! Writes a sample figure: `cargo run -p plot --example sample -- out.svg`.

use plot::{Figure, Panel, Series, Style};

fn main() -> std::io::Result<()> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "sample.svg".to_string());
    let n = 1_000_000;
    let t: Vec<f64> = (0..n).map(|i| i as f64 * 6e-5).collect();
    let mut state = 12345u64;
    let mut noise = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let tension: Vec<f64> = t
        .iter()
        .map(|&t| 1200.0 + 300.0 * (0.8 * t).sin() + 60.0 * noise())
        .collect();
    let mut spiky = tension.clone();
    spiky[700_000] = 2300.0;
    let model: Vec<f64> = t
        .iter()
        .map(|&t| 1200.0 + 300.0 * (0.8 * t).sin())
        .collect();
    let ts: Vec<f64> = (0..61).map(|i| i as f64).collect();
    let set: Vec<f64> = ts
        .iter()
        .map(|&t| if (t as i64 / 10) % 2 == 0 { 0.5 } else { -0.3 })
        .collect();
    let speed: Vec<f64> = ts.iter().map(|&t| (t * 0.3).cos() * 0.4).collect();
    let mut gappy = speed.clone();
    gappy[20] = f64::NAN;
    let fig = Figure::new("Winch 2 — run 17 (sample)")
        .panel(
            Panel::new("Line tension", "time [s]", "tension [N]")
                .line("measured (1e6 samples)", &t, &spiky)
                .series(
                    Series::new("model", &t, &model, Style::Line)
                        .dashed()
                        .color("#000"),
                )
                .hline(2000.0, "SWL 2000 N")
                .span(20.0, 28.0),
        )
        .panel(
            Panel::new("Payout speed", "time [s]", "speed [m/s]")
                .step("setpoint", &ts, &set)
                .points("sampled", &ts, &gappy)
                .hline(0.0, ""),
        )
        .panel(Panel::new("Empty panel", "time [s]", "—"));
    fig.save_svg(std::path::Path::new(&path))?;
    println!("wrote {path} ({} bytes)", fig.to_svg().len());
    Ok(())
}
