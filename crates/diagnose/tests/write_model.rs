//! The `--write-model` form of the two effects the force law gained last (Stribeck
//! friction, the second harmonic): the written file reads back to the same model, the
//! physics force law of the model read back is the term the tool fitted, and the
//! simulator runs it.

use diagnose::bench::{base_scenario, calibrate, conceal, nominal_model};
use diagnose::stage::{self, col, Signals};
use diagnose::{ModelFile, Options};
use physics::{EffectId, Effects};

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn a_written_stribeck_and_second_harmonic_model_round_trips_and_is_the_fitted_force_law() {
    let c = calibrate(60.0);
    // both concealed in the true plant of a closed-loop run, at 3× the noise
    let mut s = base_scenario(60.0, 1);
    conceal(
        &mut s.actuator.effects,
        EffectId::StribeckFriction,
        3.0,
        0.4,
        &c,
    );
    conceal(
        &mut s.actuator.effects,
        EffectId::SecondHarmonicMoment,
        3.0,
        0.4,
        &c,
    );
    let truth = s.actuator.effects;
    let run = sim::run(&s).expect("the concealed scenario runs");
    let rec = diagnose::Recording::from_daq(&run.daq);
    let given = nominal_model();
    let d = diagnose::diagnose(&rec, &given, &Options::default(), &mut |_| {});
    let mut ids: Vec<&str> = d.effects.iter().map(|e| e.id.as_str()).collect();
    ids.sort();
    assert_eq!(
        ids,
        ["second_harmonic_moment", "stribeck_friction"],
        "{:?}",
        d.rejected
    );

    // the written model: only these two effects, near the truth
    let w = d.corrected;
    assert_eq!(w.actuator, given.actuator);
    let st = w.effects.stribeck_friction.expect("stribeck written");
    let h2 = w
        .effects
        .second_harmonic_moment
        .expect("second harmonic written");
    assert_eq!(
        w.effects,
        Effects {
            stribeck_friction: Some(st),
            second_harmonic_moment: Some(h2),
            ..Effects::default()
        }
    );
    let ts = truth.stribeck_friction.unwrap();
    let th = truth.second_harmonic_moment.unwrap();
    assert!((st.c_st / ts.c_st - 1.0).abs() < 0.3, "{st:?} vs {ts:?}");
    assert!((st.v_st / ts.v_st - 1.0).abs() < 0.3, "{st:?} vs {ts:?}");
    let herr = (h2.b2_sin - th.b2_sin).hypot(h2.b2_cos - th.b2_cos) / th.b2_sin.hypot(th.b2_cos);
    assert!(herr < 0.3, "{h2:?} vs {th:?}");

    // the file form: the effect tables with their parameters, read back to the same model
    let text = w.to_toml();
    for key in [
        "[effects.stribeck_friction]",
        "c_st = ",
        "v_st = ",
        "[effects.second_harmonic_moment]",
        "b2_sin = ",
        "b2_cos = ",
    ] {
        assert!(text.contains(key), "{key} missing in\n{text}");
    }
    let dir = std::env::temp_dir().join(format!("diagnose-write-model-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("corrected.toml");
    std::fs::write(&path, &text).expect("write the model"); // as `--write-model` does
    let back = ModelFile::read(&path).expect("the written model reads");
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(back, w);
    // the findings report the model file's values
    for f in &d.effects {
        let id: EffectId = f.id.parse().unwrap();
        for (k, v) in back.effects.params(id).unwrap() {
            assert_eq!(f.params[k], v, "{id}.{k}");
        }
    }

    // the physics force law of the model read back, against the given model's, is the
    // tool's fitted term: its parameters on the tool's columns, through the load cell
    let am0 = given.actuator_model();
    let sig0 = Signals::new(&rec, &given);
    let sig1 = Signals::new(&rec, &back);
    let cols = stage::columns(&rec, &am0, &sig0);
    let z = stage::stribeck_column(&rec, &am0, &sig0, st.v_st);
    let n = rec.len();
    let term_st: Vec<f64> = (0..n).map(|i| st.c_st * z[i]).collect();
    let term_h2: Vec<f64> = (0..n)
        .map(|i| h2.b2_sin * cols[col::SIN2][i] + h2.b2_cos * cols[col::COS2][i])
        .collect();
    let fitted: Vec<f64> = (0..n).map(|i| term_st[i] + term_h2[i]).collect();
    let delta: Vec<f64> = (0..n).map(|i| sig1.f_model[i] - sig0.f_model[i]).collect();
    let scale = dsp::rms(&fitted);
    assert!(scale > 2.0 * c.noise, "{scale} vs noise {}", c.noise);
    assert!(max_abs_diff(&delta, &fitted) < 1e-9 * scale);
    // each effect alone is its finding's term (the RMS the tool reports for it)
    for (id, term) in [
        (EffectId::StribeckFriction, &term_st),
        (EffectId::SecondHarmonicMoment, &term_h2),
    ] {
        let mut alone = back;
        for other in EffectId::ALL.into_iter().filter(|&o| o != id) {
            alone.effects.disable(other);
        }
        let f1 = Signals::new(&rec, &alone).f_model;
        let delta: Vec<f64> = (0..n).map(|i| f1[i] - sig0.f_model[i]).collect();
        assert!(max_abs_diff(&delta, term) < 1e-9 * scale, "{id}");
        let finding = d.effects.iter().find(|f| f.id == id.as_str()).unwrap();
        let rel = dsp::rms(&delta) / finding.rms_contribution - 1.0;
        assert!(rel.abs() < 1e-6, "{id}: {rel}");
    }
    // and the corrected model explains the residual the given one leaves
    assert!(
        d.rms_after < 0.5 * d.rms_before,
        "{} {}",
        d.rms_after,
        d.rms_before
    );

    // the simulator runs the written model as its plant; its force differs from the
    // nominal plant's by about the fitted term's size
    let mut sw = base_scenario(60.0, 1);
    sw.actuator = back.actuator_model();
    let with = sim::run(&sw).expect("the written model runs in the simulator");
    let nominal = sim::run(&base_scenario(60.0, 1)).expect("the nominal plant runs");
    let df: Vec<f64> = (0..with.daq.t.len())
        .map(|i| with.daq.f[i] - nominal.daq.f[i])
        .collect();
    let rdf = dsp::rms(&df);
    assert!(rdf > 0.3 * scale && rdf < 3.0 * scale, "{rdf} vs {scale}");
}
