//! Writes a figure with many legend entries and awkward ranges:
//! `cargo run -p plot --example legend_wrap -- out.svg`.

use plot::{Figure, Panel};

fn main() -> std::io::Result<()> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "legend_wrap.svg".to_string());
    let t: Vec<f64> = (0..400).map(|i| 1000.0 + i as f64 * 0.0025).collect();
    let mut p = Panel::new(
        "Eight winches & <their> tensions",
        "time [s]",
        "tension [MN]",
    );
    for k in 0..8 {
        let y: Vec<f64> = t
            .iter()
            .map(|&t| 2.0e6 + 1.0e5 * k as f64 + 4.0e4 * (t * 3.0 + k as f64).sin())
            .collect();
        p = p.line(&format!("winch {k} line tension"), &t, &y);
    }
    let small: Vec<f64> = t.iter().map(|&t| 1e-6 * (t * 7.0).sin()).collect();
    let fig = Figure::new("Legend wrapping and number formats")
        .panel(p)
        .panel(Panel::new("Micro signal", "time [s]", "strain [-]").line("", &t, &small))
        .panel(Panel::new("Constant", "time [s]", "y").line("const", &t, &vec![5.0; t.len()]));
    fig.save_svg(std::path::Path::new(&path))
}
