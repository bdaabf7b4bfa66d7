//! Every bad input of tests/bad-inputs is refused with exit code 2 and a
//! message naming the flag or key, before any work or output.

#[path = "../../../tests/bad-inputs/harness.rs"]
mod harness;

#[test]
fn bad_inputs_are_refused_by_name() {
    let n = harness::run_cases("bundle-test", env!("CARGO_BIN_EXE_bundle-test"));
    assert!(n >= 46, "{n} cases");
}
