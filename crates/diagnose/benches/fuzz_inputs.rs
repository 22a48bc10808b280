//! `cargo bench -p diagnose --bench fuzz_inputs`: fuzzing of what a user feeds
//! `winch diagnose` (issue 11): the CSV reader and the model TOML, on mutations of
//! real inputs (CSVs the tests use and the code writes, the model files of the tests
//! and of `--write-model`), and the whole tool on recordings and models with numbers
//! swapped for anything in range. Counts inputs, panics and hangs; exits non-zero on
//! either. `FUZZ_INPUTS`, `FUZZ_SEED` override (see `fuzz/mod.rs`).

#[path = "fuzz/mod.rs"]
mod fuzz;

use diagnose::bench::{base_scenario, nominal_model, per_cycle_recording};
use diagnose::recording::{COLUMNS, LIMITS};
use diagnose::{ModelFile, Options, Recording, SensorChain};
use fuzz::Rng;
use physics::effects::*;
use physics::{ActuatorModel, ActuatorParams};
use std::time::Duration;

/// The CLI test's CSV form: 600 rows at 200 Hz.
fn test_csv() -> String {
    let mut s = String::from("t,theta_c,theta_s,theta_w,f,f_c\n");
    for i in 0..600 {
        let t = i as f64 * 0.005;
        s.push_str(&format!(
            "{t},{},{},{},8,8\n",
            1.3 + t.sin(),
            1.3 + t.sin(),
            t.sin()
        ));
    }
    s
}

/// CSVs: the tests' forms and what the code writes (`Recording::to_csv` of a simulated
/// DAQ log and of a per-cycle log), reordered with an extra column and CRLF, with a BOM.
fn csv_seeds() -> Vec<Vec<u8>> {
    let s = base_scenario(3.5, 1);
    let run = sim::run(&s).expect("the bench scenario runs");
    let mut daq = Recording::from_daq(&run.daq);
    let keep = 700.min(daq.len());
    for v in [
        &mut daq.t,
        &mut daq.theta_c,
        &mut daq.theta_s,
        &mut daq.theta_w,
        &mut daq.f,
        &mut daq.f_c,
    ] {
        v.truncate(keep);
    }
    let cycles = per_cycle_recording(&s, &run);
    let mut reordered = String::from("f_c,f,theta_w,extra,theta_s,theta_c,t\r\n");
    for i in 0..600 {
        reordered.push_str(&format!("5,4,3,x,2,1,{}\r\n", i as f64 * 0.005));
    }
    let plain = test_csv();
    vec![
        plain.clone().into_bytes(),
        daq.to_csv().into_bytes(),
        cycles.to_csv().into_bytes(),
        reordered.into_bytes(),
        [
            b"\xEF\xBB\xBF".as_slice(),
            plain.replace('\n', "\r\n").as_bytes(),
        ]
        .concat(),
    ]
}

/// Model files: the issue's form, the CLI test's, the nominal and a model with every
/// table (the `--write-model` form).
fn model_seeds() -> Vec<Vec<u8>> {
    let issue = "[actuator]\nk_theta_r = 8.235   # N/rad\ntheta_0 = 0.30      # rad\ntau_cs = 0.0062     # s\nr0 = 0.06           # m\n[effects.coulomb_friction]   # optional\nc_s = 0.03\n";
    let mut all = ActuatorModel::paper().effects;
    all.servo_delay = Some(ServoDelay { tau: 0.0071 });
    all.stiffness_change = Some(StiffnessChange {
        k_theta_r: 7.6,
        at: 300.0,
        ramp: 20.0,
    });
    all.spring_offset_change = Some(SpringOffsetChange {
        theta_0: 0.36,
        at: 300.0,
        ramp: 0.0,
    });
    all.spring_nonlinearity = Some(SpringNonlinearity { k2: 0.4 });
    all.backlash = Some(Backlash { b: 0.002 });
    all.force_sensor_bias = Some(ForceSensorBias { b0: 0.05 });
    all.servo_dynamics = Some(ServoDynamics {
        omega: 400.0,
        zeta: 0.7,
    });
    all.stribeck_friction = Some(StribeckFriction {
        c_st: 0.01,
        v_st: 0.05,
    });
    all.second_harmonic_moment = Some(SecondHarmonicMoment {
        b2_sin: 0.01,
        b2_cos: -0.02,
    });
    let full = ModelFile {
        actuator: ActuatorParams::paper(),
        effects: all,
        sensor: Some(SensorChain::default()),
    };
    vec![
        issue.as_bytes().to_vec(),
        "[actuator]\nk_theta_r = 8.235   # N/rad\ntheta_0 = 0.30      # rad\ntau_cs = 0.0062     # s, servo delay\nr0 = 0.06           # m\n".as_bytes().to_vec(),
        nominal_model().to_toml().into_bytes(),
        full.to_toml().into_bytes(),
    ]
}

/// The CSV reader: an accepted file has every value finite and in range, time
/// increasing, enough rows.
fn csv_target(input: &[u8]) -> Result<(), String> {
    let r = Recording::parse_csv(input, "fuzz.csv").map_err(|e| e.to_string())?;
    let cols = [&r.t, &r.theta_c, &r.theta_s, &r.theta_w, &r.f, &r.f_c];
    for (k, c) in cols.iter().enumerate() {
        assert_eq!(c.len(), r.len(), "column {}", COLUMNS[k]);
        assert!(
            c.iter().all(|v| v.is_finite() && v.abs() <= LIMITS[k].0),
            "an accepted {} out of range",
            COLUMNS[k]
        );
    }
    assert!(r.t.windows(2).all(|w| w[0] < w[1]), "time not increasing");
    assert!(r.len() >= diagnose::recording::MIN_ROWS);
    Ok(())
}

/// The model file: an accepted model validates, round-trips through its own text
/// (`--write-model`), and its sensor chain filters a signal to finite values.
fn model_target(input: &[u8]) -> Result<(), String> {
    let text = std::str::from_utf8(input).map_err(|e| format!("fuzz.toml: not UTF-8: {e}"))?;
    let m = ModelFile::parse(text, "fuzz.toml").map_err(|e| e.to_string())?;
    m.actuator_model()
        .validate()
        .expect("an accepted model validates");
    let again = ModelFile::parse(&m.to_toml(), "again.toml").expect("the written model reads");
    assert_eq!(again, m, "the model round-trips");
    let chain = m.sensor_chain();
    let x: Vec<f64> = (0..200).map(|i| (i as f64 * 0.01).sin()).collect();
    for dt in [1.0 / 1200.0, 0.005] {
        assert!(chain.apply(&x, dt).iter().all(|v| v.is_finite()));
    }
    assert!(chain.group_delay().is_finite());
    Ok(())
}

/// A number in a column's range (log-uniform magnitude, either sign, or the limit).
fn in_range(rng: &mut Rng, limit: f64) -> String {
    if rng.one_in(5) {
        return format!("{}", if rng.one_in(2) { limit } else { -limit });
    }
    let v = limit * 10f64.powf(-(rng.below(1500) as f64) / 100.0);
    format!("{}", if rng.one_in(2) { v } else { -v })
}

/// The whole tool on a recording and a model that both read: a few cells or
/// parameters swapped for any value in range. It must end with finite results or an
/// error that says which (`Diagnosis::check`), never a panic or a hang.
fn diagnose_target(csv: &[u8], model: &[u8]) -> Result<(), String> {
    let rec = Recording::parse_csv(csv, "fuzz.csv").map_err(|e| e.to_string())?;
    let text = std::str::from_utf8(model).map_err(|e| e.to_string())?;
    let m = ModelFile::parse(text, "fuzz.toml").map_err(|e| e.to_string())?;
    let opts = Options {
        bootstrap: 40,
        decoys: 19,
        ..Options::default()
    };
    let d = diagnose::diagnose(&rec, &m, &opts, &mut |_| {});
    d.check().map_err(|e| format!("fuzz.csv: {e}"))
}

fn main() {
    let csvs = csv_seeds();
    let models = model_seeds();
    let bound = Duration::from_secs(2);
    let mut out = Vec::new();
    out.push(fuzz::run(
        "diagnose-csv",
        fuzz::count(200_000),
        bound,
        |rng| {
            let seed = rng.pick(&csvs).clone();
            fuzz::mutate(rng, &csvs, &seed)
        },
        csv_target,
    ));
    out.push(fuzz::run(
        "diagnose-model",
        fuzz::count(1_000_000),
        bound,
        |rng| {
            let seed = rng.pick(&models).clone();
            fuzz::mutate(rng, &models, &seed)
        },
        model_target,
    ));
    // the tool end to end: inputs are `csv \0 model`, numbers swapped within range
    let full = models[3].clone();
    out.push(fuzz::run(
        "diagnose-run",
        fuzz::count(200).min(2000),
        Duration::from_secs(30),
        |rng| {
            let mut csv = String::from_utf8(csvs[rng.below(3)].clone()).expect("text");
            let mut lines: Vec<String> = csv.lines().map(str::to_string).collect();
            for _ in 0..1 + rng.below(5) {
                let i = 1 + rng.below(lines.len() - 1);
                let mut cells: Vec<String> = lines[i].split(',').map(str::to_string).collect();
                let k = 1 + rng.below(5); // not t: the rows must stay in order
                cells[k] = in_range(rng, LIMITS[k].0);
                lines[i] = cells.join(",");
            }
            csv = lines.join("\n") + "\n";
            let mut model = String::from_utf8(if rng.one_in(2) {
                full.clone()
            } else {
                models[1].clone()
            })
            .expect("text");
            for _ in 0..rng.below(3) {
                // a parameter set to a value of its own magnitude class, often extreme
                let lines: Vec<&str> = model.lines().collect();
                let params: Vec<usize> = (0..lines.len())
                    .filter(|&i| lines[i].contains(" = ") && !lines[i].contains("aa_order"))
                    .collect();
                let i = *rng.pick(&params);
                let key = lines[i].split(" = ").next().unwrap_or("").to_string();
                let mut new: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
                let limit = 10f64.powi(rng.below(7) as i32);
                new[i] = format!("{key} = {}", in_range(rng, limit));
                model = new.join("\n") + "\n";
            }
            [csv.as_bytes(), b"\0", model.as_bytes()].concat()
        },
        |input| {
            let cut = input.iter().position(|&b| b == 0).unwrap_or(input.len());
            diagnose_target(&input[..cut], &input[(cut + 1).min(input.len())..])
        },
    ));
    fuzz::finish(&out);
}
