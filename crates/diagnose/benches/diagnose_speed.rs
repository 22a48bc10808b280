//! `cargo bench -p diagnose`: one hour at 1 kHz (3.6 M rows) read and diagnosed;
//! prints each run, the median and the peak RSS. `DIAGNOSE_ROWS` overrides the size.

fn main() {
    let rows = std::env::var("DIAGNOSE_ROWS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3_600_000);
    match diagnose::bench::speed(rows, 3, &mut |m| eprintln!("{m}")) {
        Ok(r) => println!("{}", r.text()),
        Err(e) => {
            eprintln!("speed bench failed: {e}");
            std::process::exit(1);
        }
    }
}
