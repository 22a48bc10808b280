//! The reduced proof on concealed data (the full table: `winch diagnose-bench`).
//! Few seeds, so each assertion is the bench's target applied to every run.

use diagnose::bench::*;
use diagnose::Options;
use physics::EffectId;

fn run(case: Case, seeds: std::ops::RangeInclusive<u64>, c: &Calibration) -> Vec<Outcome> {
    seeds
        .map(|s| run_case(&case, s, c, &Options::default()))
        .collect()
}

fn plain(effect: EffectId, size: f64) -> Case {
    Case {
        variant: Variant::Plain,
        effect: Some(effect),
        size,
        partner: None,
    }
}

#[test]
fn each_transmission_effect_at_a_third_of_the_noise_is_named_with_its_parameters() {
    let c = calibrate(60.0);
    let mut failures = Vec::new();
    for id in EffectId::ALL {
        if id == EffectId::ServoDelay {
            continue;
        }
        for o in run(plain(id, 0.3), 1..=2, &c) {
            let ok = o.named && o.param_error.is_some_and(|e| e <= 0.3) && o.extra.is_empty();
            if !ok {
                failures.push(format!(
                    "{id} seed {}: named {} error {:?} extra {:?}",
                    o.seed, o.named, o.param_error, o.extra
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn a_servo_delay_well_beyond_the_sampling_ambiguity_is_named() {
    let c = calibrate(60.0);
    for o in run(plain(EffectId::ServoDelay, 3.0), 1..=2, &c) {
        assert!(o.named, "{o:?}");
        assert!(o.param_error.is_some_and(|e| e <= 0.3), "{o:?}");
    }
}

#[test]
fn null_recordings_name_nothing_white_or_coloured() {
    let c = calibrate(60.0);
    for variant in [Variant::Null, Variant::NullColoured] {
        let case = Case {
            variant,
            effect: None,
            size: 0.0,
            partner: None,
        };
        for o in run(case, 1001..=1006, &c) {
            assert!(
                o.extra.is_empty(),
                "{variant:?} seed {} named {:?}",
                o.seed,
                o.extra
            );
        }
    }
}

#[test]
fn concealed_in_coloured_noise_or_mixed_or_late_it_is_still_found() {
    let c = calibrate(60.0);
    let cases = [
        Case {
            variant: Variant::Coloured,
            effect: Some(EffectId::ViscousDamping),
            size: 1.0,
            partner: None,
        },
        Case {
            variant: Variant::Mixed,
            effect: Some(EffectId::DrumInertia),
            size: 1.0,
            partner: Some(EffectId::CoulombFriction),
        },
        Case {
            variant: Variant::Partial,
            effect: Some(EffectId::StiffnessChange),
            size: 1.0,
            partner: None,
        },
        // two frictions together: the Stribeck speed is re-profiled with the Coulomb term
        Case {
            variant: Variant::Mixed,
            effect: Some(EffectId::StribeckFriction),
            size: 1.0,
            partner: Some(EffectId::CoulombFriction),
        },
        // a backlash width and a friction that trade off while terms are added
        Case {
            variant: Variant::Mixed,
            effect: Some(EffectId::Backlash),
            size: 1.0,
            partner: Some(EffectId::CoulombFriction),
        },
    ];
    for case in cases {
        for o in run(case, 1..=2, &c) {
            assert!(o.named && o.param_error.is_some_and(|e| e <= 0.3), "{o:?}");
            assert!(o.extra.is_empty(), "{o:?}");
        }
    }
}

#[test]
fn a_servo_delay_change_below_a_row_is_named_from_the_force_timing_at_both_daq_phases() {
    let c = calibrate(60.0);
    let case = plain(EffectId::ServoDelay, 0.3);
    // seeds 1 and 2 sample the physics at the two DAQ phases
    for seed in 1..=2 {
        let (rec, truth) = make_recording(&case, seed, &c);
        let d = diagnosis_of(&rec);
        let f = d
            .effects
            .iter()
            .find(|e| e.id == "servo_delay")
            .unwrap_or_else(|| panic!("seed {seed}: {:#?}", d.rejected));
        assert_eq!(f.stage, "transmission", "seed {seed}");
        let e = param_error(EffectId::ServoDelay, &truth, &d).unwrap();
        assert!(e <= 0.3, "seed {seed}: error {e}");
        let tau = truth.servo_delay();
        let ci = f.ci["tau"];
        assert!(
            ci[0] < ci[1] && ci[1] - ci[0] < 0.5 * (tau - 0.0062),
            "{ci:?}"
        );
        assert!(d.effects.len() == 1, "seed {seed}: {:?}", d.effects);
        assert!(
            d.confounded
                .iter()
                .any(|p| p.named == "servo_delay" && p.alternative == "encoder_sampling_skew"),
            "{:?}",
            d.confounded
        );
        assert_eq!(
            d.corrected.effects.servo_delay.map(|s| s.tau),
            Some(f.params["tau"])
        );
    }
}

fn diagnosis_of(rec: &diagnose::Recording) -> diagnose::Diagnosis {
    diagnose::diagnose(rec, &nominal_model(), &Options::default(), &mut |_| {})
}
