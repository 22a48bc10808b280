//! The servo_delay rows and the null rows of the bench only (for iterating):
//! `cargo run --release -p diagnose --example servo_subset [seeds] [null_seeds]`.

use diagnose::bench::*;
use diagnose::Options;
use physics::EffectId;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

fn main() {
    let args: Vec<u64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let seeds = args.first().copied().unwrap_or(10);
    let null_seeds = args.get(1).copied().unwrap_or(40);
    let c = calibrate(60.0);
    let mut jobs: Vec<(Case, u64)> = Vec::new();
    for size in [0.3, 1.0, 3.0] {
        for s in 1..=seeds {
            let case = Case {
                variant: Variant::Plain,
                effect: Some(EffectId::ServoDelay),
                size,
                partner: None,
            };
            jobs.push((case, s));
        }
    }
    for variant in [Variant::Null, Variant::NullColoured] {
        for s in 1..=null_seeds {
            let case = Case {
                variant,
                effect: None,
                size: 0.0,
                partner: None,
            };
            jobs.push((case, 1000 + s));
        }
    }
    let next = AtomicUsize::new(0);
    let out = Mutex::new(Vec::new());
    std::thread::scope(|sc| {
        for _ in 0..2 {
            sc.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                if k >= jobs.len() {
                    break;
                }
                let (case, seed) = jobs[k];
                let o = run_case(&case, seed, &c, &Options::default());
                out.lock().unwrap().push(o);
            });
        }
    });
    let mut v = out.into_inner().unwrap();
    v.sort_by(|a, b| {
        (a.case.variant, a.case.size.to_bits(), a.seed).cmp(&(
            b.case.variant,
            b.case.size.to_bits(),
            b.seed,
        ))
    });
    for o in &v {
        if o.case.effect.is_some() || !o.extra.is_empty() {
            println!(
                "{:?} size {} seed {}: named {} err {:?} extra {:?}",
                o.case.variant, o.case.size, o.seed, o.named, o.param_error, o.extra
            );
        }
    }
    println!("{}", format_table(&table(&v), &c));
}
