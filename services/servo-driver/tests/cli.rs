//! `servo-driver` started alone with a missing or wrong deployment exits non-zero with one line.

#[test]
fn config_errors_are_one_line() {
    e2e::check_config_errors(env!("CARGO_BIN_EXE_servo-driver"));
}
