//! One row per control cycle, as the stack exports a run: the drive holds each command
//! over its cycle, so the servo stage is a zero-order hold and a delay is resolved to a
//! row; within a row the tool must say so rather than name a wrong delay.

use diagnose::bench::{base_scenario, nominal_model, per_cycle_recording};
use diagnose::{Diagnosis, Options};
use physics::effects::ServoDelay;

fn diagnose_per_cycle(extra_delay: f64, seed: u64) -> Diagnosis {
    let mut s = base_scenario(30.0, seed);
    if extra_delay > 0.0 {
        s.actuator.effects.servo_delay = Some(ServoDelay {
            tau: s.actuator.actuator.tau_cs + extra_delay,
        });
    }
    let run = sim::run(&s).expect("the bench scenario runs");
    let rec = per_cycle_recording(&s, &run);
    assert_eq!(rec.len(), 6000);
    diagnose::diagnose(&rec, &nominal_model(), &Options::default(), &mut |_| {})
}

#[test]
fn the_right_model_on_per_cycle_rows_names_nothing() {
    for seed in [1, 2] {
        let d = diagnose_per_cycle(0.0, seed);
        assert!(
            d.servo_hold.starts_with("one row per control cycle"),
            "{}",
            d.servo_hold
        );
        assert!(d.effects.is_empty(), "seed {seed}: {:?}", d.effects);
        let why = &d
            .rejected
            .iter()
            .find(|r| r.id == "servo_delay")
            .unwrap()
            .reason;
        assert!(
            why.contains("(5.00, 10.00] ms") && why.contains("is among them"),
            "{why}"
        );
        // the held command reproduces the shaft to the encoder's resolution
        assert!(d.servo_rms_before < 1e-4, "{}", d.servo_rms_before);
    }
}

#[test]
fn a_delay_a_whole_cycle_longer_is_named_and_one_within_the_cycle_is_not() {
    let d = diagnose_per_cycle(0.005, 1);
    let f = d
        .effects
        .iter()
        .find(|e| e.id == "servo_delay")
        .unwrap_or_else(|| panic!("{:?}", d.rejected));
    let tau = f.params["tau"];
    let [lo, hi] = f.ci["tau"];
    assert!((tau - 0.0112).abs() < 0.3 * 0.005, "{tau}");
    assert!(
        lo < 0.0112 && 0.0112 <= hi && hi - lo <= 0.0051,
        "{lo} {hi}"
    );
    assert_eq!(d.corrected.effects.servo_delay.map(|s| s.tau), Some(tau));

    let d = diagnose_per_cycle(0.002, 1);
    assert!(
        d.effects.iter().all(|e| e.id != "servo_delay"),
        "{:?}",
        d.effects
    );
    let why = &d
        .rejected
        .iter()
        .find(|r| r.id == "servo_delay")
        .unwrap()
        .reason;
    assert!(why.contains("resolved only to a row"), "{why}");
}
