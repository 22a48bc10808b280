//! `cargo bench -p runtime --bench fuzz_deployment`: fuzzing of the deployment TOML
//! (issue 11): `Deployment::parse` on mutations of the repository's `config/*.toml` and
//! of a rig deployment with a `--write-model` model appended (bit flips, byte and line
//! inserts, deletions, truncation, numbers swapped for extremes, key renames). An
//! accepted parse also builds and checks its world. Counts inputs, panics and hangs;
//! exits non-zero on either. An input that aborts the process (an allocation failure)
//! is a crash, counted, its input and stack frame kept, and the run goes on.
//! `FUZZ_INPUTS`, `FUZZ_SEED` override (see the harness).

#[path = "../../diagnose/benches/fuzz/mod.rs"]
mod fuzz;

use runtime::Deployment;
use std::time::Duration;

fn seeds() -> Vec<Vec<u8>> {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config");
    let read = |f: &str| {
        std::fs::read(format!("{root}/{f}")).unwrap_or_else(|e| panic!("{root}/{f}: {e}"))
    };
    let single = read("single.toml");
    let model = b"\n[actuator]\nk_theta_r = 8.235\ntheta_0 = 0.3\ntau_cs = 0.0062\nr0 = 0.06\n\n[effects.coulomb_friction]\nc_s = 0.03\n\n[effects.angle_dependent_moment]\nb_sin = -0.02\nb_cos = -0.1\n";
    vec![
        single.clone(),
        read("lab.toml"),
        [single.as_slice(), model.as_slice()].concat(),
    ]
}

fn main() {
    let seeds = seeds();
    for (i, s) in seeds.iter().enumerate() {
        let text = std::str::from_utf8(s).expect("a seed is text");
        if let Err(e) = Deployment::parse(text, "seed.toml") {
            panic!("seed {i} does not parse: {e}");
        }
    }
    // in child processes: an input that aborts the process is counted and the run
    // goes on
    let out = vec![fuzz::run_isolated(
        "deployment",
        fuzz::count(100_000),
        Duration::from_secs(5),
        |rng| {
            let seed = rng.pick(&seeds).clone();
            fuzz::mutate(rng, &seeds, &seed)
        },
        |input| {
            let text =
                std::str::from_utf8(input).map_err(|e| format!("fuzz.toml: not UTF-8: {e}"))?;
            Deployment::parse(text, "fuzz.toml")
                .map(|_| ())
                .map_err(|e| e.to_string())
        },
    )];
    fuzz::finish(&out);
}
