//! The per-cycle path of the outer loop: one force allocation (N = 4 and N = 8), the
//! catenary mooring alone, one whole `OuterLoop::step`, and, for comparison, the
//! same allocation QP solved by clarabel (setup + solve, as a per-cycle use would).
//!
//! Inputs cycle through 1024 cases: poses along a slow trajectory, `w_ref` the lab
//! catenary's load there, every 8th case scaled ×15 so that it is infeasible.
//!
//! Besides criterion's report, prints the median ns per call over batches and the
//! spread of single allocations. `cargo bench -p mooring` (add `-- --quick` for a
//! shorter criterion pass; the printed medians are measured either way).

#[path = "../tests/support/clarabel_qp.rs"]
mod clarabel_qp;

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::Criterion;
use mooring::fixtures::{eight, square};
use mooring::{AllocationParams, Allocator, Mooring, MooringParams, OuterLoop, OuterLoopParams};
use physics::{Motion, Pose};

const CASES: usize = 1024;

fn motions() -> Vec<Motion> {
    (0..CASES)
        .map(|k| {
            let t = k as f64 * 0.01;
            Motion {
                pose: Pose {
                    x: 0.15 * (0.7 * t).sin(),
                    y: 0.1 * (0.45 * t).cos(),
                    psi: 0.05 * (0.3 * t).sin(),
                },
                vel: [0.1 * (0.7 * t).cos(), -0.045 * (0.45 * t).sin(), 0.015],
            }
        })
        .collect()
}

fn cases() -> Vec<(Pose, [f64; 3])> {
    let m = Mooring::new(&MooringParams::lab()).unwrap();
    motions()
        .iter()
        .enumerate()
        .map(|(k, mo)| {
            let w = m.wrench(mo).unwrap();
            let s = if k % 8 == 0 { 15.0 } else { 1.0 };
            (mo.pose, [s * w[0], s * w[1], s * w[2]])
        })
        .collect()
}

/// Median over `batches` of the mean ns per call within a batch of `per` calls.
fn median_ns(mut f: impl FnMut(), batches: usize, per: usize) -> f64 {
    let mut v: Vec<f64> = (0..batches)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..per {
                f();
            }
            t.elapsed().as_nanos() as f64 / per as f64
        })
        .collect();
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() {
    let cases = cases();
    let motions = motions();
    let al4 = Allocator::new(&AllocationParams::lab(), &square()).unwrap();
    let al8 = Allocator::new(&AllocationParams::lab(), &eight()).unwrap();
    let moor = Mooring::new(&MooringParams::lab()).unwrap();
    let infeasible = |al: &Allocator| {
        cases
            .iter()
            .filter(|(p, w)| !al.allocate(p, *w).unwrap().feasible)
            .count()
    };
    let iters = |al: &Allocator| {
        cases
            .iter()
            .map(|(p, w)| al.allocate(p, *w).unwrap().iterations)
            .max()
            .unwrap()
    };

    let mut c = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3))
        .configure_from_args();
    for (name, al) in [("allocate_n4", &al4), ("allocate_n8", &al8)] {
        let mut i = 0usize;
        c.bench_function(name, |b| {
            b.iter(|| {
                let (p, w) = &cases[i % CASES];
                i += 1;
                black_box(al.allocate(black_box(p), black_box(*w)))
            })
        });
    }
    {
        let mut i = 0usize;
        c.bench_function("mooring_wrench_catenary_4_lines", |b| {
            b.iter(|| {
                i += 1;
                black_box(moor.wrench(black_box(&motions[i % CASES])))
            })
        });
    }
    for (name, cables) in [
        ("outer_loop_step_n4", square()),
        ("outer_loop_step_n8", eight()),
    ] {
        let mut ol = OuterLoop::new(&OuterLoopParams::lab(), &cables, 0.001).unwrap();
        let mut i = 0usize;
        c.bench_function(name, |b| {
            b.iter(|| {
                i += 1;
                black_box(ol.step(black_box(Some(motions[i % CASES]))).tensions[0])
            })
        });
    }
    for (name, al) in [("clarabel_n4", &al4), ("clarabel_n8", &al8)] {
        let mut i = 0usize;
        c.bench_function(name, |b| {
            b.iter(|| {
                let (p, w) = &cases[i % CASES];
                i += 1;
                black_box(clarabel_qp::solve(
                    al,
                    p,
                    *w,
                    clarabel_qp::default_settings(),
                ))
            })
        });
    }
    c.final_summary();

    let mut med = Vec::new();
    for (n, al) in [(4, &al4), (8, &al8)] {
        let mut i = 0usize;
        let ns = median_ns(
            || {
                let (p, w) = &cases[i % CASES];
                i += 1;
                black_box(al.allocate(black_box(p), black_box(*w)).unwrap());
            },
            200,
            CASES,
        );
        med.push((n, ns, infeasible(al), iters(al)));
    }
    let mut i = 0usize;
    let moor_ns = median_ns(
        || {
            i += 1;
            black_box(moor.wrench(black_box(&motions[i % CASES])).unwrap());
        },
        200,
        CASES,
    );
    let mut step_ns = Vec::new();
    for (n, cables) in [(4, square()), (8, eight())] {
        let mut ol = OuterLoop::new(&OuterLoopParams::lab(), &cables, 0.001).unwrap();
        let mut i = 0usize;
        let ns = median_ns(
            || {
                i += 1;
                black_box(ol.step(black_box(Some(motions[i % CASES]))).tensions[0]);
            },
            200,
            CASES,
        );
        step_ns.push((n, ns));
    }
    let mut clar_ns = Vec::new();
    for (n, al) in [(4, &al4), (8, &al8)] {
        let mut i = 0usize;
        let ns = median_ns(
            || {
                let (p, w) = &cases[i % CASES];
                i += 1;
                black_box(clarabel_qp::solve(
                    al,
                    p,
                    *w,
                    clarabel_qp::default_settings(),
                ));
            },
            20,
            256,
        );
        clar_ns.push((n, ns));
    }
    // single allocations, N = 8 (timer overhead included)
    let mut single: Vec<u128> = (0..100_000)
        .map(|k| {
            let (p, w) = &cases[k % CASES];
            let t = Instant::now();
            black_box(al8.allocate(black_box(p), black_box(*w)).unwrap());
            t.elapsed().as_nanos()
        })
        .collect();
    single.sort_unstable();

    for (n, ns, inf, it) in med {
        println!(
            "median ns per allocation, N = {n}: {ns:.0} ({inf} of {CASES} cases infeasible, \
             at most {it} active-set iterations)"
        );
    }
    println!("median ns per catenary mooring wrench (4 lines): {moor_ns:.0}");
    for (n, ns) in step_ns {
        println!("median ns per OuterLoop::step (lab catenary, N = {n}): {ns:.0}");
    }
    for (n, ns) in clar_ns {
        println!("median ns per clarabel setup + solve of the same QP, N = {n}: {ns:.0}");
    }
    println!(
        "single allocations N = 8 over 100000: median {} ns, p99.9 {} ns, worst {} ns",
        single[single.len() / 2],
        single[single.len() * 999 / 1000],
        single[single.len() - 1]
    );
}
