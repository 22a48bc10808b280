//! `cargo bench -p diagnose --bench concealed`: the concealed-data table of
//! `winch diagnose-bench` (same library code). `SEEDS`, `NULL_SEEDS`, `THREADS` override.

use diagnose::bench::{self, BenchConfig};

fn env(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let cfg = BenchConfig {
        seeds: env("SEEDS", 10),
        null_seeds: env("NULL_SEEDS", 40),
        threads: env("THREADS", 2) as usize,
        ..BenchConfig::default()
    };
    let t0 = std::time::Instant::now();
    let cal = bench::calibrate(cfg.duration);
    let out = bench::run_all(&cfg, &cal, &diagnose::Options::default(), &|k, n| {
        if k % 50 == 0 || k == n {
            eprintln!("{k}/{n}");
        }
    });
    let rows = bench::table(&out);
    print!("{}", bench::format_table(&rows, &cal));
    print!("{}", bench::verdict(&rows));
    println!(
        "\n{} recordings of {:.0} s, {} threads, {:.0} s wall",
        out.len(),
        cfg.duration,
        cfg.threads,
        t0.elapsed().as_secs_f64()
    );
}
